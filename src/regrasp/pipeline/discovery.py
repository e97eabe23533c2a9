"""The objects of a dataset folder (docs/design.md §2)."""

import os
import re

from ..geometry import formats

#: Object names become hive partition values: keep them plain.
NAME_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]*$")


def discover(dataset):
    """Objects of a dataset folder.

    Every file with a supported extension (:data:`regrasp.geometry.formats.OBJECT`,
    case-insensitive) is an object named by its stem; dot-files and folders
    are skipped. Two files with one stem, and names that cannot be a
    partition value, are problems, reported with both files named.

    Parameters
    ----------
    dataset : str
        Folder to scan (not recursive).

    Returns
    -------
    objects : dict name -> path
        Sorted by name.
    problems : dict name -> reason

    Raises
    ------
    ValueError
        When ``dataset`` is not a folder.
    """
    if not os.path.isdir(dataset):
        raise ValueError(f"dataset folder {dataset!r} does not exist")
    by_stem = {}
    for entry in sorted(os.listdir(dataset)):
        path = os.path.join(dataset, entry)
        if entry.startswith(".") or not os.path.isfile(path) or not formats.is_object(entry):
            continue
        by_stem.setdefault(os.path.splitext(entry)[0], []).append(path)
    objects, problems = {}, {}
    for stem, paths in sorted(by_stem.items()):
        if len(paths) > 1:
            names = ", ".join(os.path.basename(p) for p in paths)
            problems[stem] = f"{len(paths)} files share the name {stem!r}: {names}"
        elif not NAME_PATTERN.match(stem):
            problems[stem] = (f"{os.path.basename(paths[0])}: object names may only use "
                              "letters, digits and . _ + - (rename the file)")
        else:
            objects[stem] = paths[0]
    return objects, problems
