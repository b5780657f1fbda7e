"""The built-in translator: sentence-transformers, by default the packaged all-MiniLM-L6-v2."""

from plan_kg.hookspecs import hookimpl
from plan_kg.translate import SentenceTransformerTranslator


@hookimpl
def register_translators(register):
    register("sentence-transformers", SentenceTransformerTranslator)
