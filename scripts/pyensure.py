"""`ensure(module, package)`: import a module, installing its pip package (--user) first
if it is missing. Shared by the optional comparison scripts in this directory."""

import importlib
import subprocess
import sys


def ensure(module, package):
    try:
        return importlib.import_module(module)
    except ImportError:
        subprocess.check_call(
            [sys.executable, "-m", "pip", "install", "--quiet", "--user", package]
        )
        importlib.invalidate_caches()
        return importlib.import_module(module)
