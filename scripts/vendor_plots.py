"""Build .dvc/plots/offline.html: DVC's plot page with vega, vega-lite and vega-embed inlined.

    python scripts/vendor_plots.py          # needs npm and the npm registry; run once, commit the result

`dvc plots show` writes a page whose scripts come from a CDN, so offline it is blank. .dvc/config
points `plots.html_template` at this page instead: the same three libraries, at the versions DVC's
own page asks for, taken from their npm packages (`npm pack`) and inlined with their licences.
tests/pipeline/test_plots.py opens the result in headless Chromium without a network.
"""

from __future__ import annotations

import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / ".dvc" / "plots" / "offline.html"
# the versions dvc_render.vega.VegaRenderer.SCRIPTS loads
PACKAGES = {"vega": "5.20.2", "vega-lite": "5.2.0", "vega-embed": "6.18.2"}


def package_files(name: str, version: str, into: Path) -> tuple[str, str]:
    """(the built bundle, the licence) of one npm package."""
    tgz = subprocess.run(["npm", "pack", f"{name}@{version}", "--silent"], cwd=into, check=True,
                         capture_output=True, text=True).stdout.strip().splitlines()[-1]
    with tarfile.open(into / tgz) as tar:
        bundle = tar.extractfile(f"package/build/{name}.min.js").read().decode()
        licence = tar.extractfile("package/LICENSE").read().decode()
    if "</script" in bundle or any(f"{{{p}}}" in bundle for p in ("plot_divs", "scripts", "refresh_tag")):
        sys.exit(f"{name}@{version}: the bundle cannot be inlined as is")
    return bundle, licence


def main() -> None:
    parts, notices = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for name, version in PACKAGES.items():
            bundle, licence = package_files(name, version, Path(tmp))
            parts.append(f"<script>/* {name}@{version} */\n{bundle}\n</script>")
            notices.append(f"{name}@{version}:\n{licence.replace('--', '- -')}")
    page = f"""<!DOCTYPE html>
<html>
<head>
    {{refresh_tag}}
    <meta charset="utf-8">
    <title>DVC Plot</title>
    <!-- Built by scripts/vendor_plots.py: DVC's plot page with its scripts inlined, so it renders
         offline. Licences of the inlined libraries:

{chr(10).join(notices)}
    -->
    {chr(10).join(parts)}
    <style>
        table {{
            border-spacing: 15px;
        }}
    </style>
</head>
<body>
    {{plot_divs}}
</body>
</html>
"""
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(page)
    print(f"wrote {OUT} ({OUT.stat().st_size / 1024:.0f} KiB)")


if __name__ == "__main__":
    main()
