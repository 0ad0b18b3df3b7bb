# The scene's config files, the stages' source digests and the numba warm-up.


rule scene_config:
    """The validated scene as JSON (config.json: the input of summary.json, whose provenance is the whole scene)."""
    output: "results/{scene}/config.json"
    params:
        digest=lambda wc: config_hash(scene_cfg(wc)),
        scene=lambda wc: json.dumps(scene_cfg(wc), sort_keys=True),
    log: "results/{scene}/logs/scene_config.log"
    conda: ENV
    localrule: True
    # a shell command, not a run: block (Snakemake runs those through an unquoted interpreter path)
    shell: "jamflow workflow write-json --out {output:q} --json {params.scene:q} > {log:q} 2>&1"


rule config_part:
    """The part {part} of the scene (jamflow.pipeline.scenes.config_part), the input of the stages
    that read it: rewritten, and so rerunning them, only when that part changes (params)."""
    output: "results/{scene}/config/{part}.json"
    wildcard_constraints: part="|".join(scenes.CONFIG_PARTS)
    params: part=lambda wc: json.dumps(scenes.config_part(scene_cfg(wc), wc.part), sort_keys=True)
    log: "results/{scene}/logs/config_{part}.log"
    conda: ENV
    localrule: True
    shell: "jamflow workflow write-json --out {output:q} --json {params.part:q} > {log:q} 2>&1"


rule stage_digest:
    """The source digest of a stage's files (jamflow.core.sources.source_digest: sha256 of their
    names within the package and their contents)."""
    input: lambda wc: src_files(wc.stage)
    output: "results/{scene}/.sources/{stage}.sha256"
    params: root=SRC
    log: "results/{scene}/logs/digest_{stage}.log"
    conda: ENV
    localrule: True
    shell: "jamflow workflow digest --root {params.root:q} --out {output:q} {input:q} > {log:q} 2>&1"


rule warm_numba:
    """Compile the numba kernels once (cache=True) before parallel jobs race to compile them."""
    output: touch("results/{scene}/.numba_warm")
    log: "results/{scene}/logs/warm_numba.log"
    conda: ENV
    threads: 1
    shell: "jamflow workflow warm > {log:q} 2>&1"
