"""What a person looks at: report pictures (:mod:`.figures`) and the interactive 3D viewer
page of an object (:mod:`.viewer`)."""
