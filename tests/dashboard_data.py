"""Reading the every-replay table back out of a dashboard page (the JSON its script renders)."""

from __future__ import annotations

import json
import re
from typing import Any


def replay_rows(page: str) -> list[list[Any]]:
    """The table's rows, each as the 11 column values (texts resolved; numbers, None for a dash;
    the figure column the case's anchor, or None)."""
    found = re.search(r"<script type='application/json' id='replay-data'>(.*?)</script>", page, re.S)
    assert found, "the page has no replay data"
    data = json.loads(found.group(1).replace("<\\/", "</"))
    strings = data["strings"]
    return [
        [strings[v] if i not in (7, 9, 10) else v for i, v in enumerate(row[:10])]
        + [strings[row[10]] if row[10] >= 0 else None]
        for row in data["rows"]
    ]
