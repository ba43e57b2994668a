"""The semantic model of a ruleset and the analysis that builds it from the AST."""

from rulec.model.analyse import analyse
from rulec.model.ir import DEFAULT_AGENT, Model

__all__ = ["DEFAULT_AGENT", "Model", "analyse"]
