"""Values put inside a page's `<script>`: JSON in which every character that could close the script
element or start markup is escaped (`<`, `>`, `&`, and U+2028/U+2029, which end a line in older
JavaScript), so text read from a file (a method name, a scene file name, a stop reason) stays data.
`json.dumps` alone leaves `</script>` as it is: a value holding it ends the script and starts HTML.

Text shown from such values is put in the page with `textContent`, never `innerHTML`.
"""

from __future__ import annotations

import json
from typing import Any

_ESCAPES = str.maketrans({"<": "\\u003c", ">": "\\u003e", "&": "\\u0026", "\u2028": "\\u2028",
                          "\u2029": "\\u2029"})


def script_json(value: Any) -> str:
    """`value` as a JavaScript literal safe anywhere inside `<script>...</script>`."""
    return json.dumps(value).translate(_ESCAPES)
