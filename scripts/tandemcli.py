"""What the scripts need of tandem and of its JSON files: run the binary (env TANDEM,
default target/release/tandem) and read its output or a JSON file. Standard library only.
"""

import json
import os
import subprocess


def load(path):
    """A JSON file."""
    with open(path) as f:
        return json.load(f)


def tandem(*args):
    """tandem's standard output for ARGS; a failing command raises CalledProcessError."""
    exe = os.environ.get("TANDEM", "target/release/tandem")
    return subprocess.run([exe, *args], check=True, capture_output=True, text=True).stdout


def tandem_json(*args):
    """tandem's `--json` output for ARGS, parsed."""
    return json.loads(tandem(*args))
