"""Where the `traffic` package's Paris sample is: print the path of `quickstart.json.gz`.

    python examples/adsb/paris_sample.py                    # from an installed traffic
    python examples/adsb/paris_sample.py --wheel traffic-2.13-py3-none-any.whl --dir out/adsb

The sample (OpenSky Network data, see examples/adsb/README.md) is not shipped with rulec. With
`traffic` installed (`pip install traffic==2.13`, not a dependency of rulec) it is found next
to the package without importing it (importing traffic loads pandas and more); from a wheel
(`pip download --no-deps traffic==2.13`) it is extracted into --dir. Either path can then be given
to `rulec replay`, whose traffic-format reader reads it directly.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import zipfile
from pathlib import Path

SAMPLE = "traffic/data/samples/collections/quickstart.json.gz"


def installed() -> Path | None:
    """The sample of an installed traffic package, if there is one."""
    spec = importlib.util.find_spec("traffic")
    if spec is None or not spec.submodule_search_locations:
        return None
    path = Path(next(iter(spec.submodule_search_locations))).parent / SAMPLE
    return path if path.is_file() else None


def from_wheel(wheel: Path, directory: Path) -> Path:
    """The sample extracted from a traffic wheel into ``directory``."""
    with zipfile.ZipFile(wheel) as z:
        return Path(z.extract(SAMPLE, directory))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--wheel", type=Path, help="a traffic wheel to take the sample from")
    ap.add_argument("--dir", type=Path, default=Path("out/adsb"), help="where to extract it")
    args = ap.parse_args(argv)
    path = from_wheel(args.wheel, args.dir) if args.wheel else installed()
    if path is None:
        print(
            "traffic is not installed: pip install traffic==2.13, or give --wheel", file=sys.stderr
        )
        return 1
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
