"""What every ``binpick`` subcommand shares: the exit statuses and the check of an output
file's path, the recipe of the scene options (:mod:`binpick.cli`)."""

from pathlib import Path

from scenes.errors import InputError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERNAL = 0, 1, 2, 3


def out_file(path, what, option="--out"):
    """``Path`` of a file to write, refused in one line unless its folder exists and is writable."""
    import os

    out = Path(path)
    if out.exists() and out.is_dir():
        raise InputError(f"{option} {out}: a folder; expected the path of the {what} file to write")
    if not out.parent.exists():
        raise InputError(f"{option} {out}: folder {out.parent} does not exist; expected an existing folder")
    if not os.access(out.parent, os.W_OK) or (out.exists() and not os.access(out, os.W_OK)):
        raise InputError(f"{option} {out}: not writable; expected a {what} file path you may write")
    return out


def recipe_from_args(args):
    """The ``scenes.recipe.SceneRecipe`` of ``--recipe``, or of ``--part``/``--count``/``--units``/
    ``--density``/``--seed``."""
    from scenes.library import is_mesh_path
    from scenes.recipe import PartCount, SceneRecipe

    if args.recipe:
        return SceneRecipe.load(args.recipe)
    spec = str(Path(args.part).resolve()) if is_mesh_path(args.part) else args.part
    return SceneRecipe(parts=(PartCount(spec, args.count, args.units, args.density),), seed=args.seed)


def text_table(header, rows):
    """``str``: ``header`` and ``rows`` (sequences of str) as aligned columns, a rule under the header."""
    table = [tuple(map(str, header))] + [tuple(map(str, r)) for r in rows]
    widths = [max(len(r[i]) for r in table) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths)).rstrip() for row in table]
    return "\n".join([lines[0], "  ".join("-" * w for w in widths)] + lines[1:])
