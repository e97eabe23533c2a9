"""The workflow's side of regrasp: the objects of a dataset folder (:mod:`.discovery`), user
queries (:mod:`.queries`) and their answers (:mod:`.answers`), stage statuses
(:mod:`.status`), progress lines (:mod:`.progress`), what each job declares (:mod:`.jobs`),
config checks (:mod:`.config`), one module per stage (:mod:`.stages`) and the files between
stages (:mod:`.io`); docs/design.md §2, §3, §8."""
