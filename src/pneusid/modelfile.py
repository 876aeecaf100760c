"""Former home of the model file, kept so that existing scripts still import.

It re-exports, unchanged, the names of :mod:`pneusid.ident.modelfile`, where the
model file now lives with the rest of identification. New code imports from
there (or from :mod:`pneusid.ident`: ``from pneusid.ident import read_model``).
"""

from pneusid.ident.modelfile import *  # noqa: F403
from pneusid.ident.modelfile import __all__  # noqa: F401
