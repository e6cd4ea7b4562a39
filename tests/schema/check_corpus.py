#!/usr/bin/python3
"""Checks tests/schema/corpus.json against schemas/*.schema.json with Debian's python3-jsonschema.

The C++ API test (CorpusAgreesWithTheServer) posts the same cases to the running server; both
check the same `valid` flag, so schema and server agree on every case.
Usage: check_corpus.py SCHEMA_DIR CORPUS
"""
import json
import pathlib
import sys

import jsonschema


def main() -> int:
    schema_dir, corpus_path = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    paths = {p.name.removesuffix(".schema.json"): p.resolve()
             for p in schema_dir.glob("*.schema.json")}
    schemas = {name: json.loads(p.read_text()) for name, p in paths.items()}
    # Offline, from the repository's files alone: each schema's relative $id and $refs resolve
    # against its file URI, as for any tool given the file.
    store = {paths[name].as_uri(): s for name, s in schemas.items()}
    failures = 0
    cases = json.loads(corpus_path.read_text())
    for case in cases:
        schema = schemas[case["target"]]
        jsonschema.Draft202012Validator.check_schema(schema)
        resolver = jsonschema.RefResolver(paths[case["target"]].as_uri(), schema, store=store)
        validator = jsonschema.Draft202012Validator(schema, resolver=resolver)
        errors = list(validator.iter_errors(case["body"]))
        if (not errors) != case["valid"]:
            failures += 1
            why = "; ".join(e.message for e in errors) or "no error"
            print(f"MISMATCH {case['name']!r}: expected valid={case['valid']}, schema says {why}")
    print(f"{len(cases) - failures}/{len(cases)} corpus cases agree with the schema")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
