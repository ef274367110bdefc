"""Parameter profiles: deep-merge ``params/<name>.yaml`` over ``params.yaml``.

``python -m fgcore.profiles paper`` prints the merged params; ``--write`` replaces params.yaml
(keep it under git to go back). Profiles: ``paper`` (the paper's sizes, for bigger hardware) and
``tiny`` (the end-to-end test's few objects and iterations; never for results).
"""

from __future__ import annotations

import sys
from pathlib import Path

import yaml

from fgcore.config import check_sections, load_params, read_yaml
from fgcore.errors import ConfigError


def deep_merge(a: dict, b: dict) -> dict:
    """``b`` over ``a``: mappings merge key by key, everything else is replaced."""
    out = dict(a)
    for k, v in b.items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def merged(profile: str, root: str | Path = ".") -> dict:
    """params.yaml with ``params/<profile>.yaml`` merged over it (one-line error if missing)."""
    root = Path(root)
    path = root / "params" / f"{profile}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in (root / "params").glob("*.yaml"))
        raise ConfigError(f"{path}: unknown profile {profile!r} (known: {', '.join(known)})")
    over = read_yaml(path, "profile") or {}
    if not isinstance(over, dict):
        raise ConfigError(f"{path}: expected a mapping of sections at the top level")
    check_sections(over, str(path))
    return deep_merge(load_params(root / "params.yaml"), over)


def main(argv: list[str]) -> int:
    if not argv:
        print("usage: python -m fgcore.profiles PROFILE [--write]", file=sys.stderr)
        return 2
    try:
        params = merged(argv[0])
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = yaml.safe_dump(params, sort_keys=False)
    if "--write" in argv[1:]:
        Path("params.yaml").write_text(text)
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
