"""How long reading a legal YAML file at the size limit takes, against PyYAML's own loaders.

    python benchmarks/yaml_load.py [--megabytes 10]

Two files just under the limit: a diagram of many small blocks, and one long list of
numbers. Each is read by hrisim's loader (libyaml, line numbers, limits checked) and, for
comparison, by ``yaml.load`` with ``CSafeLoader`` and with the pure-Python ``SafeLoader``.
"""

from __future__ import annotations

import argparse
import gc
import tempfile
import time
from pathlib import Path

import yaml

from hrisim.core.yamlio import load_yaml


def many_blocks(size: int) -> str:
    lines, total, i = ["blocks:"], 0, 0
    while total < size:
        line = f"  c{i}: {{type: Constant, value: [{i}.5, 2.0, 3.0, 4.0], note: 1 ms}}"
        lines.append(line)
        total += len(line) + 1
        i += 1
    return "\n".join(lines[:-1]) + "\n"


def long_list(size: int) -> str:
    text = "value: [" + ", ".join(f"{0.1 * x:.6f}" for x in range(size // 9)) + "]\n"
    return text[:size].rsplit(",", 1)[0] + "]\n"


def timed(fn, *args) -> float:
    gc.collect()
    start = time.perf_counter()
    fn(*args)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--megabytes", type=float, default=10.0)
    size = int(parser.parse_args().megabytes * 1_000_000) - 1000
    with tempfile.TemporaryDirectory() as folder:
        for name, text in (("many blocks", many_blocks(size)), ("long list", long_list(size))):
            path = Path(folder) / "big.yaml"
            path.write_text(text)
            ours = timed(load_yaml, path)
            libyaml = timed(yaml.load, text, yaml.CSafeLoader)
            python = timed(yaml.load, text, yaml.SafeLoader)
            print(f"{name:12s} {path.stat().st_size / 1e6:5.1f} MB: hrisim {ours:6.2f} s, "
                  f"CSafeLoader {libyaml:6.2f} s ({ours / libyaml:.2f} x), "
                  f"SafeLoader {python:6.2f} s ({ours / python:.2f} x)")


if __name__ == "__main__":
    main()
