"""Test set-up: make `helpers` importable and run from the repository root (doctests use its paths)."""
import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
os.chdir(HERE.parent)
