"""Object geometry: the file formats regrasp reads (:mod:`.formats`), polygons
(:mod:`.polygon`), generated shapes (:mod:`.shapes`) and mesh preparation (:mod:`.mesh`)."""
