"""``samplerbench schema``: print the experiment config JSON Schema (editor completion).

Point a YAML language server at it, e.g. a first line
``# yaml-language-server: $schema=samplerbench.schema.json`` in the config.
"""

from __future__ import annotations

HELP = "print the experiment config JSON Schema"


def add_arguments(parser) -> None:
    parser.add_argument("--out", metavar="FILE", help="write the schema to FILE instead of stdout")


def run(args) -> int:
    import json

    from harness.config import json_schema

    text = json.dumps(json_schema(), indent=2, sort_keys=False) + "\n"
    if args.out:
        from harness.store import write_text_atomic

        write_text_atomic(args.out, text)
    else:
        print(text, end="")
    return 0
