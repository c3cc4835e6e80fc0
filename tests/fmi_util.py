"""Helpers of the FMI tests: FMPy instances driven step by step, and a scenario file writer."""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import tomli_w


def write_scenario(path: Path, doc: dict[str, Any]) -> Path:
    """Write a scenario document as TOML; returns the path."""
    path.write_bytes(tomli_w.dumps(doc).encode())
    return path


class Instance:
    """One FMPy co-simulation instance with name-based get/set (valueReferences looked up once)."""

    def __init__(self, fmu: Any, refs: dict[str, int]) -> None:
        self.fmu = fmu
        self.refs = refs

    def set(self, **values: float) -> None:
        self.fmu.setReal([self.refs[n] for n in values], list(values.values()))

    def get(self, *names: str) -> list[float]:
        return list(self.fmu.getReal([self.refs[n] for n in names]))

    def initialize(self, **parameters: float) -> None:
        self.fmu.setupExperiment(startTime=0.0)
        if parameters:
            self.set(**parameters)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()


@contextmanager
def fmu_instances(path: str | Path, n: int = 1) -> Iterator[list[Instance]]:
    """``n`` instantiated (not yet initialized) instances of the FMU at ``path``, freed at exit."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(path))
    refs = {v.name: v.valueReference for v in md.modelVariables}
    unzipped = extract(str(path))
    instances = []
    try:
        for i in range(n):
            fmu = FMU2Slave(
                guid=md.guid,
                unzipDirectory=unzipped,
                modelIdentifier=md.coSimulation.modelIdentifier,
                instanceName=f"instance{i}",
            )
            fmu.instantiate()
            instances.append(Instance(fmu, refs))
        yield instances
    finally:
        for inst in instances:
            try:
                inst.fmu.terminate()
            except Exception:  # already terminated (a test checks terminate itself)
                pass
            inst.fmu.freeInstance()
        shutil.rmtree(unzipped, ignore_errors=True)


MODELS = Path(__file__).resolve().parent / "fmu_models"
EXAMPLES = Path(__file__).resolve().parent.parent / "examples" / "fmi"


def build_fmu(model: str, dest: Path, **newargs: Any) -> Path:
    """Build the slave ``<model>.py`` (tests/fmu_models/ or examples/fmi/) into ``dest`` (a .fmu path).

    ``newargs`` replace defaults of the model's ``__init__`` (build-time variants)."""
    import sys

    from pythonfmu import FmuBuilder

    script = MODELS / f"{model}.py"
    if not script.is_file():
        script = EXAMPLES / f"{model}.py"
    try:
        return Path(FmuBuilder.build_FMU(script, dest=dest, newargs=newargs or None))
    finally:
        sys.modules.pop(model, None)
        if str(script.parent) in sys.path:
            sys.path.remove(str(script.parent))
