# Copyright 2026 The debc_ros Authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The tuned presets: debc, smc and adaptive tuned by one procedure, from committed tune results.

Each tuned preset is the tuned.json of one ``tune`` run (docs/tuning.md) next to this module,
one per controller rate: ``fair`` at 1 kHz, ``fair_500hz`` at 500 Hz, each with the stated
robustness margin. Regenerate them with::

    tune --output runs/tune && cp runs/tune/tuned.json debc_ros/core/controllers/fair.json
    tune --output runs/tune500 --rate 500 && \
        cp runs/tune500/tuned.json debc_ros/core/controllers/fair_500hz.json

and then docs/fair-comparison.md (its first lines say how). Their settings hold the command.
fair_edge.json is the first tune, stable only at the edge (margin 0, one sample of delay): the
comparison sets it beside the others; it is no preset, as one of its laws diverges with one
more sample of delay.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources
import json
from typing import Any

FAIR_FILE = 'fair.json'
#: The preset name of a law's tuned gains at 1 kHz.
FAIR = 'fair'
#: Every tuned preset and its file; its settings give the rate it was tuned for.
TUNED_PRESETS = {FAIR: FAIR_FILE, 'fair_500hz': 'fair_500hz.json'}
#: The edge-tuned result the comparison sets beside the tuned presets.
EDGE_FILE = 'fair_edge.json'


@lru_cache(maxsize=None)
def _read(name: str) -> dict[str, Any] | None:
    path = resources.files(__package__).joinpath(name)
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding='utf-8'))


def tuned_result(preset: str = FAIR) -> dict[str, Any]:
    """Read a tuned preset's committed tune result from the installed package (once)."""
    result = _read(TUNED_PRESETS[preset])
    if result is None:
        msg = f'no {TUNED_PRESETS[preset]} next to {__name__}: run tune (docs/tuning.md)'
        raise FileNotFoundError(msg)
    return result


def fair_result() -> dict[str, Any]:
    """Read the committed 1 kHz tune result."""
    return tuned_result(FAIR)


def edge_result() -> dict[str, Any]:
    """Read the committed edge-tuned result (margin 0), compared beside the tuned presets."""
    result = _read(EDGE_FILE)
    if result is None:
        msg = f'no {EDGE_FILE} next to {__name__}'
        raise FileNotFoundError(msg)
    return result


def tuned_laws(preset: str = FAIR) -> tuple[str, ...]:
    """Laws a tuned preset covers, in its tune's order; none if its file is not there."""
    result = _read(TUNED_PRESETS[preset])
    return () if result is None else tuple(result['controllers'])


def fair_laws() -> tuple[str, ...]:
    """Laws the committed 1 kHz tune covered, in its order."""
    return tuned_laws(FAIR)


def tuned_gains(law: str, preset: str = FAIR) -> dict[str, Any]:
    """Every gain of the law's tuned preset; a copy, so no caller changes the preset."""
    return json.loads(json.dumps(tuned_result(preset)['controllers'][law]['gains']))


def fair_gains(law: str) -> dict[str, Any]:
    """Every gain of the law's ``fair`` preset (1 kHz)."""
    return tuned_gains(law, FAIR)


def tuned_preset_for(rate: float) -> str | None:
    """Name the tuned preset whose tune ran at this rate (Hz), if one is committed."""
    for preset, name in TUNED_PRESETS.items():
        result = _read(name)
        if result is not None and result['settings']['rate'] == rate:
            return preset
    return None
