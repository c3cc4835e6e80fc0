"""Build examples/fmi/shepherd_pack.fmu from ShepherdPack.py with pythonfmu (no compiler needed).

python examples/fmi/build_pack.py [OUT.fmu]
"""

import sys
from pathlib import Path

from pythonfmu import FmuBuilder

here = Path(__file__).resolve().parent
out = Path(sys.argv[1]) if len(sys.argv) > 1 else here / "shepherd_pack.fmu"
print(FmuBuilder.build_FMU(here / "ShepherdPack.py", dest=out))
