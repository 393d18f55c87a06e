"""Regenerate the vendored Foxglove JSON schemas from the npm package ``@foxglove/schemas``.

The package (MIT, maintained by Foxglove in ``foxglove/foxglove-sdk``) ships every schema as a
JSON-schema object in ``dist/jsonschema/index.js``; this script downloads the pinned version
with ``npm pack``, checks its checksum, and writes the schemas our MCAP logs use to
``pipeline/formats/schemas/foxglove.<Name>.json``. Needs ``npm`` and ``node``.

Usage: ``python scripts/vendor_foxglove_schemas.py``
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import tarfile
import tempfile
from pathlib import Path

PACKAGE, VERSION = "@foxglove/schemas", "2.1.0"
SHA1 = "0d489800ae6478c453e4718b3dec552bcb608995"  #: npm's dist.shasum of the tarball
NAMES = ("FrameTransforms", "PoseInFrame", "SceneUpdate", "JointStates")
OUT = Path(__file__).resolve().parents[1] / "pipeline" / "formats" / "schemas"


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(["npm", "pack", f"{PACKAGE}@{VERSION}", "--silent"], cwd=tmp, check=True,
                       capture_output=True)
        tarball = next(Path(tmp).glob("*.tgz"))
        digest = hashlib.sha1(tarball.read_bytes()).hexdigest()
        if digest != SHA1:
            raise SystemExit(f"{tarball.name}: sha1 {digest}, expected {SHA1}")
        with tarfile.open(tarball) as archive:
            archive.extractall(tmp, filter="data")
        script = ("const s = require(process.argv[1]);"
                  "console.log(JSON.stringify(Object.fromEntries("
                  "process.argv.slice(2).map(n => [n, s[n]]))));")
        dumped = subprocess.run(["node", "-e", script,
                                 str(Path(tmp) / "package/dist/jsonschema/index.js"), *NAMES],
                                check=True, capture_output=True, text=True).stdout
    for name, schema in json.loads(dumped).items():
        (OUT / f"foxglove.{name}.json").write_text(json.dumps(schema, indent=2) + "\n")
        print(f"wrote foxglove.{name}.json")


if __name__ == "__main__":
    main()
