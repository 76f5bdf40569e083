"""A small, safe expression language for integrands declared in YAML.

``compile_expr("exp(-(x0**2 + x1**2)) * (x0 < 0.5)", dims=2)`` returns a function of an
(N, d) float64 array.  The text is parsed with :func:`ast.parse` and only the nodes
below are accepted; evaluation walks that tree over numpy arrays.  Nothing is passed
to ``eval``: no attribute access, no subscripts other than ``x[k]``, no names other
than the coordinates and the constants, no calls other than the listed functions.
(Hand-written because the libraries that parse formulas -- ``sympy.sympify``,
``pandas.eval`` -- evaluate Python under the hood.)

Grammar (Python syntax):

* numbers; ``pi``, ``e``; coordinates ``x0 .. x{d-1}`` or ``x[0] .. x[d-1]``;
* ``+ - * / ** %`` and unary ``- +``;
* comparisons ``< <= > >=`` (chained allowed) give 1.0 or 0.0 (indicators);
  ``and``, ``or``, ``not`` combine them;
* ``a if cond else b``;
* functions: see :data:`FUNCTIONS`.
"""

from __future__ import annotations

import ast
import math
import operator

import numpy as np

#: Longest accepted expression (characters) and most AST nodes: bounds parse time and
#: recursion depth on hostile input.
MAX_LENGTH = 2000
MAX_NODES = 400

FUNCTIONS = {
    "exp": np.exp,
    "log": np.log,
    "sqrt": np.sqrt,
    "abs": np.abs,
    "sin": np.sin,
    "cos": np.cos,
    "tan": np.tan,
    "arctan": np.arctan,
    "atan": np.arctan,
    "arcsin": np.arcsin,
    "arccos": np.arccos,
    "sinh": np.sinh,
    "cosh": np.cosh,
    "tanh": np.tanh,
    "floor": np.floor,
    "ceil": np.ceil,
    "sign": np.sign,
    "min": np.minimum,
    "max": np.maximum,
    "atan2": np.arctan2,
    "hypot": np.hypot,
}
_ARITY = {"min": 2, "max": 2, "atan2": 2, "hypot": 2}
CONSTANTS = {"pi": math.pi, "e": math.e}
_BIN = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.Pow: operator.pow,
    ast.Mod: operator.mod,
}
_CMP = {ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge}


class ExprError(ValueError):
    """An expression outside the accepted grammar (message names what and where)."""


def _coord(name: str, dims: int) -> int | None:
    if len(name) > 1 and name[0] == "x" and name[1:].isdigit():
        k = int(name[1:])
        if k >= dims:
            raise ExprError(f"coordinate {name} is past the integrand's dims ({dims}: x0..x{dims - 1})")
        return k
    return None


def _check(node, dims: int) -> None:
    """Raise ExprError unless every node of the tree is in the grammar."""
    if isinstance(node, ast.Expression):
        return _check(node.body, dims)
    if isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            raise ExprError(f"only numbers are allowed as constants, got {node.value!r}")
        return None
    if isinstance(node, ast.Name):
        if node.id in CONSTANTS or _coord(node.id, dims) is not None:
            return None
        raise ExprError(f"unknown name {node.id!r} (allowed: x0..x{dims - 1}, x[k], pi, e)")
    if isinstance(node, ast.Subscript):
        if not (
            isinstance(node.value, ast.Name)
            and node.value.id == "x"
            and isinstance(node.slice, ast.Constant)
            and isinstance(node.slice.value, int)
            and not isinstance(node.slice.value, bool)
        ):
            raise ExprError("only x[k] with an integer k may be subscripted")
        if not 0 <= node.slice.value < dims:
            raise ExprError(f"x[{node.slice.value}] is past the integrand's dims ({dims})")
        return None
    if isinstance(node, ast.BinOp):
        if type(node.op) not in _BIN:
            raise ExprError(f"operator {type(node.op).__name__} is not allowed (allowed: + - * / ** %)")
        _check(node.left, dims)
        return _check(node.right, dims)
    if isinstance(node, ast.UnaryOp):
        if not isinstance(node.op, (ast.USub, ast.UAdd, ast.Not)):
            raise ExprError(f"unary {type(node.op).__name__} is not allowed")
        return _check(node.operand, dims)
    if isinstance(node, ast.Compare):
        for op in node.ops:
            if type(op) not in _CMP:
                raise ExprError(f"comparison {type(op).__name__} is not allowed (allowed: < <= > >=)")
        _check(node.left, dims)
        for c in node.comparators:
            _check(c, dims)
        return None
    if isinstance(node, ast.BoolOp):
        for v in node.values:
            _check(v, dims)
        return None
    if isinstance(node, ast.IfExp):
        for v in (node.test, node.body, node.orelse):
            _check(v, dims)
        return None
    if isinstance(node, ast.Call):
        if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
            name = node.func.id if isinstance(node.func, ast.Name) else ast.dump(node.func)[:30]
            raise ExprError(f"unknown function {name!r} (allowed: {', '.join(sorted(FUNCTIONS))})")
        if node.keywords:
            raise ExprError("keyword arguments are not allowed")
        want = _ARITY.get(node.func.id, 1)
        if len(node.args) != want:
            raise ExprError(f"{node.func.id}() takes {want} argument(s), got {len(node.args)}")
        for a in node.args:
            _check(a, dims)
        return None
    raise ExprError(f"{type(node).__name__} is not allowed in an integrand expression")


def _eval(node, x: np.ndarray):
    # numpy scalars, not Python floats: 10.0 ** 1000 is inf (counted), not OverflowError
    if isinstance(node, ast.Constant):
        return np.float64(node.value)
    if isinstance(node, ast.Name):
        if node.id in CONSTANTS:
            return np.float64(CONSTANTS[node.id])
        return x[:, int(node.id[1:])]
    if isinstance(node, ast.Subscript):
        return x[:, node.slice.value]
    if isinstance(node, ast.BinOp):
        return _BIN[type(node.op)](_eval(node.left, x), _eval(node.right, x))
    if isinstance(node, ast.UnaryOp):
        v = _eval(node.operand, x)
        if isinstance(node.op, ast.USub):
            return -v
        if isinstance(node.op, ast.Not):
            return np.where(np.asarray(v) != 0, 0.0, 1.0)
        return v
    if isinstance(node, ast.Compare):
        left = _eval(node.left, x)
        out = None
        for op, c in zip(node.ops, node.comparators):
            right = _eval(c, x)
            r = _CMP[type(op)](left, right)
            out = r if out is None else np.logical_and(out, r)
            left = right
        return np.asarray(out, dtype=np.float64)
    if isinstance(node, ast.BoolOp):
        vals = [np.asarray(_eval(v, x)) != 0 for v in node.values]
        fn = np.logical_and if isinstance(node.op, ast.And) else np.logical_or
        out = vals[0]
        for v in vals[1:]:
            out = fn(out, v)
        return out.astype(np.float64)
    if isinstance(node, ast.IfExp):
        return np.where(np.asarray(_eval(node.test, x)) != 0, _eval(node.body, x), _eval(node.orelse, x))
    if isinstance(node, ast.Call):
        return FUNCTIONS[node.func.id](*[_eval(a, x) for a in node.args])
    raise AssertionError(type(node))  # pragma: no cover - _check rejected it


class Expression:
    """A checked expression; call it with an (N, d) float64 array, get (N,) float64."""

    def __init__(self, text: str, dims: int):
        if not isinstance(text, str) or not text.strip():
            raise ExprError("the expression must be a non-empty string")
        if len(text) > MAX_LENGTH:
            raise ExprError(f"the expression is longer than {MAX_LENGTH} characters")
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as exc:
            raise ExprError(f"syntax error at column {exc.offset}: {exc.msg}") from None
        except (ValueError, RecursionError, MemoryError):
            raise ExprError("the expression cannot be parsed") from None
        n = sum(1 for _ in ast.walk(tree))
        if n > MAX_NODES:
            raise ExprError(f"the expression has {n} parts, more than {MAX_NODES}")
        _check(tree, dims)
        self.text, self.dims, self._tree = text.strip(), dims, tree.body

    def __call__(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        with np.errstate(all="ignore"):  # NaN/Inf samples are counted by the renderer
            v = _eval(self._tree, x)
        return np.broadcast_to(np.asarray(v, dtype=np.float64), (x.shape[0],)).copy()

    def __repr__(self):
        return f"Expression({self.text!r}, dims={self.dims})"


def compile_expr(text: str, dims: int) -> Expression:
    """Check ``text`` against the grammar; raises :class:`ExprError` if it is outside it."""
    return Expression(text, dims)
