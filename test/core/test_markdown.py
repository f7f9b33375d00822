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

"""The one Markdown table writer of the generated pages and reports."""

from debc_ros.core.markdown import table
import pytest


def test_a_table_is_headings_rule_and_rows():
    assert table(('law', 'RMS e (rad)'), [['debc', '0.0003'], ('smc', 0.008)]) == [
        '| law | RMS e (rad) |', '|---|---|', '| debc | 0.0003 |', '| smc | 0.008 |']


def test_a_short_row_reads_across_the_empty_cells():
    lines = table(('law', 'case', 'RMS e', 'RMS u'), [['adaptive', 'failed: diverged']])
    assert lines[-1] == '| adaptive | failed: diverged |||'
    # Every line has one more bar than cells, as a full row does.
    assert {line.count('|') for line in lines} == {5}


def test_a_row_longer_than_the_headings_is_refused():
    with pytest.raises(ValueError, match='3 cells under 2 headings'):
        table(('a', 'b'), [[1, 2, 3]])
