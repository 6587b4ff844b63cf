"""Reading a configuration file's YAML safely, within bounds (size, aliases, nodes, depth)."""

from __future__ import annotations

from pathlib import Path

import yaml

from ..errors import ConfigError

#: a configuration file larger than this is refused [bytes]
MAX_CONFIG_BYTES = 1 << 20
#: alias uses (``*name``, including merge keys) a configuration file may hold
MAX_YAML_ALIASES = 100
#: nodes a configuration may hold once every alias is expanded
MAX_YAML_NODES = 100_000
#: nesting depth of mappings and lists a configuration may reach
MAX_YAML_DEPTH = 64


class _TooBig(Exception):
    pass


def _check_yaml_graph(root):
    """Refuse a node graph with too many aliases, expanded nodes or levels (alias bombs, cycles)."""
    sizes, active, aliases = {}, set(), [0]

    def size(node, depth):
        key = id(node)
        if key in sizes:
            aliases[0] += 1
            if aliases[0] > MAX_YAML_ALIASES:
                raise _TooBig(f"more than {MAX_YAML_ALIASES} alias uses (*name); a configuration needs only a few")
            return sizes[key]
        if key in active:
            raise _TooBig("an alias refers to a node that contains it (a recursive structure)")
        if depth > MAX_YAML_DEPTH:
            raise _TooBig(f"nested more than {MAX_YAML_DEPTH} levels deep")
        active.add(key)
        n = 1
        if isinstance(node, yaml.SequenceNode):
            n += sum(size(c, depth + 1) for c in node.value)
        elif isinstance(node, yaml.MappingNode):
            n += sum(size(k, depth + 1) + size(v, depth + 1) for k, v in node.value)
        active.discard(key)
        sizes[key] = n
        if n > MAX_YAML_NODES:
            raise _TooBig(f"more than {MAX_YAML_NODES:,} values once its aliases are expanded")
        return n

    if root is not None:
        size(root, 0)


def _check_duplicate_keys(node):
    """Refuse a mapping that gives a key twice (YAML keeps the last silently)."""
    stack = [node]
    while stack:
        n = stack.pop()
        if isinstance(n, yaml.MappingNode):
            seen: dict = {}
            for k, v in n.value:
                if isinstance(k, yaml.ScalarNode):
                    if k.value in seen:
                        raise _TooBig(f"the key '{k.value}' is given twice (lines {seen[k.value] + 1} and "
                                      f"{k.start_mark.line + 1}); YAML would keep the last without a word")
                    seen[k.value] = k.start_mark.line
                stack.append(v)
        elif isinstance(n, yaml.SequenceNode):
            stack.extend(n.value)


def read_yaml(path) -> dict:
    """A YAML mapping from a configuration file, read safely.

    Refused with a ConfigError naming the file: a missing file or a folder, a file larger than
    ``MAX_CONFIG_BYTES``, text that is not UTF-8, invalid YAML, and documents whose aliases would
    expand beyond ``MAX_YAML_ALIASES`` uses or ``MAX_YAML_NODES`` values (or recurse).
    """
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"{p}: configuration file not found")
    if p.is_dir():
        raise ConfigError(f"{p}: is a folder, not a configuration file")
    try:
        n = p.stat().st_size
        if n > MAX_CONFIG_BYTES:
            raise ConfigError(f"{p}: {n:,} bytes is too large for a configuration file "
                              f"(at most {MAX_CONFIG_BYTES:,} bytes)")
        raw = p.read_bytes()[:MAX_CONFIG_BYTES + 1]
    except OSError as exc:
        raise ConfigError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    if len(raw) > MAX_CONFIG_BYTES:
        raise ConfigError(f"{p}: too large for a configuration file (at most {MAX_CONFIG_BYTES:,} bytes)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{p}: not a text configuration file (not UTF-8: byte 0x{raw[exc.start]:02x} at "
                          f"offset {exc.start})") from None
    loader = yaml.SafeLoader(text)
    try:
        root = loader.get_single_node()
        _check_yaml_graph(root)
        if root is not None:
            _check_duplicate_keys(root)
        data = loader.construct_document(root) if root is not None else None
    except _TooBig as exc:
        raise ConfigError(f"{p}: refused: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{p}: refused: nested too deeply") from None
    finally:
        loader.dispose()
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: expected a mapping of keys at the top level")
    return data
