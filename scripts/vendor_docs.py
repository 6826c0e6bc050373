"""Build docs/assets/iframe-worker-shim.js: the shim Material's offline plugin loads so that search
works from file://, taken from its npm package instead of the CDN (unpkg) the plugin points at.

    python scripts/vendor_docs.py          # needs npm and the npm registry; run once, commit the result

mkdocs.yml names the file in `extra.polyfills`, which the offline plugin then uses as it is:
tests/docs/test_site.py opens the built site in headless Chromium with the network off.
"""

from __future__ import annotations

import subprocess
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "assets" / "iframe-worker-shim.js"
PACKAGE = ("iframe-worker", "1.0.4")


def main() -> None:
    name, version = PACKAGE
    with tempfile.TemporaryDirectory() as tmp:
        tgz = subprocess.run(["npm", "pack", f"{name}@{version}", "--silent"], cwd=tmp, check=True,
                             capture_output=True, text=True).stdout.strip().splitlines()[-1]
        with tarfile.open(Path(tmp) / tgz) as tar:
            shim = tar.extractfile("package/shim/index.js").read().decode()
            licence = tar.extractfile("package/LICENSE").read().decode()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(f"/* {name}@{version}, from its npm package (scripts/vendor_docs.py).\n\n"
                   f"{licence.replace('*/', '* /')}*/\n{shim}")
    print(f"wrote {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
