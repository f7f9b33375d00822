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

"""Markdown for the generated pages and reports: one table writer for every one of them."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

__all__ = ['table']


def table(headings: Sequence[str], rows: Iterable[Sequence[object]]) -> list[str]:
    """
    Return the lines of a Markdown table: the headings, the rule, then one line per row.

    A row with fewer cells than headings (a run that failed: its last cell says why) leaves the
    remaining cells empty, written ``||``, so the note reads across them.
    """
    lines = ['| ' + ' | '.join(headings) + ' |', '|' + '---|' * len(headings)]
    for row in rows:
        cells = [str(cell) for cell in row]
        if len(cells) > len(headings):
            msg = f'a row of {len(cells)} cells under {len(headings)} headings: {cells}'
            raise ValueError(msg)
        lines.append('| ' + ' | '.join(cells) + ' ' + '|' * (len(headings) - len(cells) + 1))
    return lines
