"""jamflow.linalg: Sparse linear algebra of the contact operator N = T^t T: the CHOLMOD binding and the
factor kept current by row changes (imports core only).

Modules: cholmod, factor, ordering."""
from jamflow._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "cholmod": ["SlotFactor", "library", "amd_order"],
    "factor": ["SPDFactor", "FactorCache", "DENSE_LIMIT"],
    "ordering": ["ContactOrdering"],
})
