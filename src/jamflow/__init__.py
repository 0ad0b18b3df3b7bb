"""jamflow: hard-sphere ASM flow near jamming (Lerner, During, Wyart 2012)."""
__version__ = "0.1.0"
