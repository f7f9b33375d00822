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
The ``fair`` presets: debc, smc and adaptive tuned by one procedure, from a committed result.

fair.json next to this module is the tuned.json of a default tune run (docs/tuning.md);
regenerate it with::

    tune --output runs/tune && cp runs/tune/tuned.json debc_ros/core/controllers/fair.json

and then docs/fair-comparison.md (its first lines say how). Its settings hold the command too.
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources
import json
from typing import Any

FAIR_FILE = 'fair.json'
#: The preset name of a law's tuned gains.
FAIR = 'fair'


@lru_cache(maxsize=1)
def fair_result() -> dict[str, Any]:
    """Read the committed tune result from the installed package (once)."""
    text = resources.files(__package__).joinpath(FAIR_FILE).read_text(encoding='utf-8')
    return json.loads(text)


def fair_laws() -> tuple[str, ...]:
    """Laws the committed tune covered, in its order."""
    return tuple(fair_result()['controllers'])


def fair_gains(law: str) -> dict[str, Any]:
    """Every gain of the law's ``fair`` preset; a copy, so no caller changes the preset."""
    return json.loads(json.dumps(fair_result()['controllers'][law]['gains']))
