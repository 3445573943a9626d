"""The machine a benchmark ran on, for its results file."""

from pathlib import Path

from binpick.about import machine

__all__ = ["machine", "write_results"]


def write_results(out, name, results, report):
    """Write ``results`` as ``<out>/<name>.json`` and ``report(results)`` (Markdown) as
    ``<out>/<name>.md``, each atomically, and print the report."""
    import json

    from scenes.files import atomic_write_text

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    text = report(results)
    atomic_write_text(out / f"{name}.json", json.dumps(results, indent=2) + "\n")
    atomic_write_text(out / f"{name}.md", text)
    print(text)
