"""The files between stages: Parquet tables (:mod:`.tables`), their Arrow conversions
(:mod:`.arrow`) and the small artefacts (:mod:`.artifacts`: JSON statuses, PLY meshes, NPZ
labels), every one written atomically."""
