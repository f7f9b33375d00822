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

"""docs/README.md lists every page, and every link of the docs reaches its file and heading."""

from pathlib import Path
import re

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / 'docs'
PAGES = sorted([ROOT / 'README.md', *DOCS.glob('*.md')])
LINK = re.compile(r'\[[^\]]*\]\(([^)\s]+)\)')
FENCE = re.compile(r'^```.*?^```', re.S | re.M)


def links(page: Path) -> list[str]:
    """Return the relative link targets of a page, code blocks and spans left out."""
    text = FENCE.sub('', page.read_text(encoding='utf-8'))
    text = re.sub(r'`[^`\n]*`', '', text)
    return [t for t in LINK.findall(text) if not re.match(r'[a-z]+:', t)]


def slug(heading: str) -> str:
    """Return the anchor GitHub gives a heading: lower case, punctuation dropped, hyphens."""
    return re.sub(r'[^\w\- ]', '', heading.strip().lower()).replace(' ', '-')


def anchors(page: Path) -> set[str]:
    text = FENCE.sub('', page.read_text(encoding='utf-8'))
    return {slug(m[1]) for m in re.finditer(r'^#+\s+(.*)$', text, re.M)}


def test_the_index_lists_every_page_of_docs():
    listed = {(DOCS / t.split('#')[0]).resolve() for t in links(DOCS / 'README.md')}
    pages = {p.resolve() for p in DOCS.iterdir() if p.is_file() and p.name != 'README.md'}
    assert sorted(p.name for p in pages - listed) == []


def broken_links(page: Path) -> list[str]:
    broken = []
    for target in links(page):
        path, _, anchor = target.partition('#')
        file = (page.parent / path).resolve() if path else page
        if not file.exists():
            broken.append(f'{target}: no such file')
        elif anchor and file.suffix == '.md' and anchor not in anchors(file):
            broken.append(f'{target}: no heading with that anchor in {file.name}')
    return broken


@pytest.mark.parametrize('page', PAGES, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_every_link_reaches_its_file_and_heading(page):
    assert broken_links(page) == []


def test_slugs_follow_github():
    assert slug('Fast DDS: the 333 ms stall, and why') == 'fast-dds-the-333-ms-stall-and-why'
    assert slug('`bench_batch.py`') == 'bench_batchpy'
    assert slug('Executor and timing (2 cores, Python 3.11)') == \
        'executor-and-timing-2-cores-python-311'


def test_a_broken_link_is_found(tmp_path):
    page = tmp_path / 'a.md'
    (tmp_path / 'b.md').write_text('# Only heading\n', encoding='utf-8')
    page.write_text('[x](b.md#only-heading) [y](b.md#missing) `[z](gone.md)` [w](gone.md)\n',
                    encoding='utf-8')
    assert broken_links(page) == ['b.md#missing: no heading with that anchor in b.md',
                                  'gone.md: no such file']
