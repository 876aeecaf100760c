"""jsonschema, imported for pneusid's file formats without a grammar they never use.

Every pneusid file format (raw-log manifest, model, gains, rig) is validated with
:mod:`jsonschema`. At import, jsonschema builds the checkers of its string formats, and for
the "iri" and "iri-reference" formats it imports the optional ``rfc3987_syntax`` package when
installed (Jupyter's dependencies install it), whose grammar takes one to three seconds to
build -- in every process: each CLI call, each notebook kernel of ``pneusid run``. No pneusid
schema uses an IRI format. jsonschema imports that package under ``suppress(ImportError)``, so
marking it absent for the duration of this one import makes jsonschema skip it; the mark is
then removed, so the rest of the process may still import ``rfc3987_syntax`` (only
jsonschema's own "iri" format check stays off, which nothing of ours asks for). A process that
imported jsonschema before pneusid keeps the jsonschema it has.

Modules that validate a file do it with :func:`first_error` (the schema compiled once,
:func:`validator`), or import jsonschema from here::

    from pneusid._jsonschema import jsonschema

and :mod:`pneusid.pipeline` imports it before nbformat does (nbformat validates notebooks with
jsonschema too), so the parent of the notebook kernels skips the grammar as well.
"""

from __future__ import annotations

import sys
from functools import lru_cache

from pneusid._files import packaged_schema

__all__ = ["jsonschema", "validator", "first_error"]

_SKIPPED = "rfc3987_syntax"


def _import_jsonschema():
    """Import jsonschema with ``rfc3987_syntax`` marked absent during the import only.

    Returns
    -------
    module
        The :mod:`jsonschema` module.

    Raises
    ------
    ImportError
        When jsonschema itself is not installed.
    """
    if "jsonschema" in sys.modules or _SKIPPED in sys.modules:
        import jsonschema  # already imported, or the process decided about the grammar itself
        return jsonschema
    sys.modules[_SKIPPED] = None  # type: ignore[assignment]
    try:
        import jsonschema  # here: the one import, with the grammar marked absent around it
    finally:
        if sys.modules.get(_SKIPPED, 0) is None:
            del sys.modules[_SKIPPED]
    return jsonschema


jsonschema = _import_jsonschema()


@lru_cache(maxsize=None)
def validator(schema_name: str, branch: str | None = None):
    """The validator of a schema shipped in ``pneusid/schemas``: the schema checked
    against its metaschema and compiled once per process, for every document after.

    Parameters
    ----------
    schema_name : str
        File name in ``pneusid/schemas`` (``"gains.schema.json"``).
    branch : str or None
        Validate against ``$defs/<branch>`` alone (one version of a format whose
        top level is a ``oneOf`` of versions, so that messages name the field).

    Returns
    -------
    jsonschema.Draft202012Validator
    """
    schema = packaged_schema(schema_name)
    jsonschema.Draft202012Validator.check_schema(schema)
    if branch is not None:
        schema = {"$ref": f"#/$defs/{branch}", "$defs": schema["$defs"]}
    return jsonschema.Draft202012Validator(schema)


def first_error(doc, schema_name: str, branch: str | None = None):
    """The most relevant error of `doc` against a shipped schema (jsonschema's
    ``best_match``), or None when it is valid; see :func:`validator`.

    >>> first_error({"format": "pneusid-gains"}, "gains.schema.json").message
    "'verdict' is a required property"
    >>> first_error({"version": 2}, "model.schema.json", "version2").json_path
    '$'
    >>> validator("gains.schema.json") is validator("gains.schema.json")
    True
    """
    return jsonschema.exceptions.best_match(validator(schema_name, branch).iter_errors(doc))
