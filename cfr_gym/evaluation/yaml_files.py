"""YAML from files someone handed over: plain data only, bounded in size, nesting and expansion.

``yaml.safe_load`` already builds nothing but data, but its aliases let a file of a few hundred
bytes stand for billions of nodes (each alias of an alias multiplies them), and its nesting is
bounded only by Python's recursion limit. :func:`read_yaml` refuses aliases (``*name``, and the
``<<`` merges that need them) and nesting deeper than :data:`MAX_DEPTH`, and texts over
:data:`MAX_BYTES`, each with a one-line ``ValueError`` naming the file.
"""

from __future__ import annotations

from typing import Any

MAX_BYTES = 64 * 2**20
#: levels of lists and mappings inside one another (a scenario file needs about 6)
MAX_DEPTH = 32


def read_yaml(text: str, source: str) -> Any:
    """The data of YAML ``text`` (from ``source``, named in errors): aliases, deep nesting and huge texts refused."""
    try:
        import yaml
    except ImportError as exc:
        raise ValueError(f"reading {source} needs PyYAML: pip install pyyaml") from exc

    if len(text) > MAX_BYTES:
        raise ValueError(f"{source}: {len(text)} characters, more than the {MAX_BYTES} a YAML file may have")

    class BoundedLoader(yaml.SafeLoader):
        depth = 0

        def compose_node(self, parent: Any, index: Any) -> Any:
            if self.check_event(yaml.AliasEvent):
                mark = self.peek_event().start_mark
                raise ValueError(
                    f"{source}: line {mark.line + 1}: YAML aliases (*name) are not allowed: write the value out"
                )
            self.depth += 1
            try:
                if self.depth > MAX_DEPTH:
                    mark = self.peek_event().start_mark
                    raise ValueError(f"{source}: line {mark.line + 1}: nested deeper than {MAX_DEPTH} levels")
                return super().compose_node(parent, index)
            finally:
                self.depth -= 1

    loader = BoundedLoader(text)
    try:
        return loader.get_single_data()
    except yaml.YAMLError as exc:
        raise ValueError(f"{source} is not valid YAML: {' '.join(str(exc).split())}") from None
    finally:
        loader.dispose()
