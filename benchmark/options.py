"""NAME=VALUE options (a shield's config fields on a command line), parsed without the CLI's dependencies, so that
`python -m benchmark.training` on a machine with the core packages only reads them as `shieldbench` does."""

from __future__ import annotations


def parse_options(items, what: str) -> dict:
    """NAME=VALUE items into a dict: true/false as booleans, integers, floats, anything else as text. A malformed
    or repeated item is a ValueError naming `what`."""
    options = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name.isidentifier() or not text.strip():
            raise ValueError(f"{what}: expected NAME=VALUE, got {item!r}")
        if name in options:
            raise ValueError(f"{what}: {name} given twice")
        text = text.strip()
        if text.lower() in ("true", "false"):
            value = text.lower() == "true"
        else:
            try:
                value = int(text)
            except ValueError:
                try:
                    value = float(text)
                except ValueError:
                    value = text
        options[name] = value
    return options
