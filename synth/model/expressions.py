"""Safe parsing of user expressions into SymPy, through a whitelist of syntax nodes.

User text is parsed with `ast.parse` and every node is checked against a
whitelist before it is turned into SymPy; nothing is ever evaluated by Python,
and `sympify`/`parse_expr` never see the raw string.  `Min` and `Max` become
`Piecewise` here so that derivatives taken later are almost-everywhere ones
(no Heaviside).

Example:
    >>> import sympy
    >>> x = symbol("x")
    >>> parse_expression("2*x**2 + sqrt(x)", {"x": x})
    sqrt(x) + 2*x**2
"""
from __future__ import annotations

import ast
import difflib
import math
from typing import Callable, Mapping

import sympy

from synth.errors import ExpressionError

FUNCTIONS: dict[str, Callable[..., sympy.Basic]] = {}
CONSTANTS = {"pi": sympy.pi}
#: Names a model may not declare: they are functions or constants of the syntax.
RESERVED = frozenset({"sqrt", "exp", "log", "sin", "cos", "tan", "atan", "atan2",
                      "sinh", "cosh", "tanh", "Abs", "abs", "sign", "Min", "Max",
                      "Piecewise", "pi", "t", "True", "False"})


def symbol(name: str) -> sympy.Symbol:
    """The one SymPy symbol synth uses for a declared name (always real).

    Example:
        >>> symbol("E").is_real
        True
    """
    return sympy.Symbol(name, real=True)


#: a condition lifted out of Piecewise operands may have at most this many alternatives
MAX_LIFTED_TERMS = 256


def relation(rel: type, lhs: sympy.Expr, rhs: sympy.Expr) -> sympy.Basic:
    """`rel(lhs, rhs)` with any Piecewise operand lifted out into a plain condition.

    A comparison of a Piecewise value (a Min, a Max) is the disjunction over its
    pieces of "this piece is active and its value compares", so conditions only
    ever compare Piecewise-free expressions (SymPy would build ITE terms that
    neither lambdify nor the code printers take).

    Example:
        >>> x, y = symbol("x"), symbol("y")
        >>> relation(sympy.Ge, sympy.Piecewise((x, x >= y), (y, True)), 1)
        ((x >= 1) & (x >= y)) | ((y >= 1) & (x < y))
    """
    lhs, rhs = (number(v) if isinstance(v, (int, float)) else v for v in (lhs, rhs))
    for side in (lhs, rhs):
        pieces = [p for p in sympy.preorder_traversal(side) if isinstance(p, sympy.Piecewise)]
        if not pieces:
            continue
        pw = pieces[0]
        terms, earlier = [], []
        for value, cond in pw.args:
            guard = sympy.And(cond, *[sympy.Not(c) for c in earlier])
            inner = relation(rel, lhs.xreplace({pw: value}), rhs.xreplace({pw: value}))
            terms.append(sympy.And(guard, inner))
            earlier.append(cond)
        out = sympy.Or(*terms)
        if len(sympy.Or.make_args(out)) > MAX_LIFTED_TERMS:
            raise ExpressionError(f"a comparison of Piecewise/Min/Max values is too complex "
                                  f"(more than {MAX_LIFTED_TERMS} alternatives)")
        return out
    return rel(lhs, rhs)


def _min_max(rel: type):
    def build(*args: sympy.Expr) -> sympy.Expr:
        """Min/Max of n arguments as n pieces: argument i wins if it beats every later one."""
        if len(args) < 2:
            raise ExpressionError("Min/Max need at least two arguments")
        pieces = [(a, sympy.And(*[relation(rel, a, b) for b in args[i + 1:]]))
                  for i, a in enumerate(args[:-1])]
        return sympy.Piecewise(*pieces, (args[-1], True))
    return build


FUNCTIONS.update({
    "sqrt": sympy.sqrt, "exp": sympy.exp, "log": sympy.log, "sin": sympy.sin,
    "cos": sympy.cos, "tan": sympy.tan, "atan": sympy.atan, "atan2": sympy.atan2,
    "sinh": sympy.sinh, "cosh": sympy.cosh, "tanh": sympy.tanh,
    "Abs": sympy.Abs, "abs": sympy.Abs, "sign": sympy.sign,
    "Min": _min_max(sympy.Le), "Max": _min_max(sympy.Ge),
})
_ARITY = {"atan2": 2}

_BINARY = {ast.Add: lambda a, b: a + b, ast.Sub: lambda a, b: a - b,
           ast.Mult: lambda a, b: a * b, ast.Div: lambda a, b: a / b,
           ast.Pow: lambda a, b: a ** b,
           ast.BitAnd: lambda a, b: sympy.And(a, b), ast.BitOr: lambda a, b: sympy.Or(a, b)}
MAX_EXPONENT = 1000
#: limits of one expression (characters, syntax-tree nodes, nesting depth), each with its message
MAX_EXPRESSION_LENGTH = 10000
MAX_EXPRESSION_NODES = 4000
MAX_EXPRESSION_DEPTH = 100
#: a constant's power with a root larger than this is evaluated numerically, not exactly
MAX_ROOT = 12
_CONDITIONS = (sympy.core.relational.Relational, sympy.And, sympy.Or, sympy.Not,
               sympy.logic.boolalg.BooleanAtom)
_SYMBOLS = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/", ast.Pow: "**"}
_COMPARE = {ast.Lt: sympy.Lt, ast.LtE: sympy.Le, ast.Gt: sympy.Gt, ast.GtE: sympy.Ge}


def not_real_reason(expr: sympy.Basic) -> str | None:
    """Why `expr` is not a real, finite expression (None when it is).

    Example:
        >>> not_real_reason(symbol("x") * (-1) ** sympy.Rational(1, 3))
        'a root of a negative number, (-1)**(1/3)'
    """
    if expr.has(sympy.I, sympy.nan, sympy.zoo, sympy.oo, -sympy.oo):
        return "contains I, nan or oo"
    for p in expr.atoms(sympy.Pow):
        if p.base.is_Number and p.base < 0 and not p.exp.is_Integer:
            return f"a root of a negative number, {sympy.sstr(p)}"
    return None


#: the largest magnitude a number may have (beyond it, double precision is infinite)
MAX_MAGNITUDE = 1.7976931348623157e308


def number(value: float | int | str) -> sympy.Expr:
    """A literal as an exact SymPy number: the decimal it is written as, never a binary Float.

    Exact literals keep arithmetic on constants exact, so 1/(0.3 - 0.1) + 1/(0.1 - 0.3)
    is 0 and not a rounding residue that would pass for a coefficient.

    Example:
        >>> number(2.0), number(0.5), number(0.1), number("2.5e-7")
        (2, 1/2, 1/10, 1/4000000)
    """
    if isinstance(value, bool):
        raise ExpressionError("a boolean is not a number")
    if isinstance(value, int):
        if abs(value) > MAX_MAGNITUDE:
            raise ExpressionError(f"number with {len(str(abs(value)))} digits is too large "
                                  "(beyond double precision)")
        return sympy.Integer(value)
    value = float(value)
    if not math.isfinite(value):
        raise ExpressionError(f"number {value} is not finite")
    return sympy.Rational(repr(value))


class _Converter:
    def __init__(self, names: Mapping[str, sympy.Basic]):
        self.names = names

    def convert(self, node: ast.AST) -> sympy.Basic:
        method = getattr(self, "_" + type(node).__name__, None)
        if method is None:
            raise ExpressionError(f"syntax not allowed in an expression: {_describe(node)}")
        return method(node)

    def _Expression(self, node: ast.Expression):
        return self.convert(node.body)

    def _Constant(self, node: ast.Constant):
        if node.value is True:
            return sympy.true
        if isinstance(node.value, (int, float)) and not isinstance(node.value, bool):
            return number(node.value)
        raise ExpressionError(f"literal {node.value!r} is not allowed in an expression")

    def _Name(self, node: ast.Name):
        if node.id in self.names:
            return self.names[node.id]
        if node.id in CONSTANTS:
            return CONSTANTS[node.id]
        if node.id in FUNCTIONS:
            raise ExpressionError(f"function '{node.id}' used without arguments")
        close = difflib.get_close_matches(node.id, list(self.names), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        raise ExpressionError(f"unknown symbol '{node.id}'{hint}")

    def _BinOp(self, node: ast.BinOp):
        op = _BINARY.get(type(node.op))
        if op is None:
            extra = " (use ** for powers)" if isinstance(node.op, ast.BitXor) else ""
            raise ExpressionError(f"operator {_describe(node.op)} is not allowed{extra}")
        left, right = self.convert(node.left), self.convert(node.right)
        arithmetic = not isinstance(node.op, (ast.BitAnd, ast.BitOr))
        if arithmetic and (isinstance(left, _CONDITIONS) or isinstance(right, _CONDITIONS)):
            raise ExpressionError(f"'{_SYMBOLS.get(type(node.op), '?')}' takes numbers, not a condition")
        if isinstance(node.op, ast.Pow) and getattr(right, "is_Number", False):
            # SymPy folds number**number exactly: 9**9**9 would not finish, and an
            # exact power of a huge base is as bad as a huge exponent.
            if abs(right) > MAX_EXPONENT:
                raise ExpressionError(f"exponent {right} is too large (at most {MAX_EXPONENT})")
            if getattr(left, "is_Number", False) and left != 0 and \
                    abs(float(right)) * abs(math.log10(abs(float(left)))) > 308:
                raise ExpressionError(f"the constant {left}**{right} is beyond double precision")
            if getattr(left, "is_Number", False) and left > 0 and right.is_Rational and right.q > MAX_ROOT:
                # SymPy's exact Rational**Rational factors integers: with a large root it does not
                # finish. Such a constant is irrational anyway: take its value.
                value = sympy.Pow(left, right, evaluate=False).evalf(30)
                return _finite_real(sympy.Float(value, 17), node)
        return _finite_real(op(left, right), node)

    def _UnaryOp(self, node: ast.UnaryOp):
        if isinstance(node.op, (ast.USub, ast.UAdd)):
            operand = self.convert(node.operand)
            if isinstance(operand, _CONDITIONS):
                raise ExpressionError("a sign takes a number, not a condition")
            return -operand if isinstance(node.op, ast.USub) else operand
        raise ExpressionError(f"operator {_describe(node.op)} is not allowed")

    def _Compare(self, node: ast.Compare):
        terms = [self.convert(node.left)] + [self.convert(c) for c in node.comparators]
        parts = []
        for op, left, right in zip(node.ops, terms, terms[1:]):
            rel = _COMPARE.get(type(op))
            if rel is None:
                raise ExpressionError(f"comparison {_describe(op)} is not allowed "
                                      "(only < <= > >=: equality has measure zero)")
            parts.append(relation(rel, left, right))
        return sympy.And(*parts) if len(parts) > 1 else parts[0]

    def _Call(self, node: ast.Call):
        if not isinstance(node.func, ast.Name):
            raise ExpressionError(f"only plain function names may be called, not {_describe(node.func)}")
        name = node.func.id
        if node.keywords or any(isinstance(a, ast.Starred) for a in node.args):
            raise ExpressionError(f"{name}(): keyword or starred arguments are not allowed")
        if name == "Piecewise":
            return self._piecewise(node)
        if name not in FUNCTIONS:
            raise ExpressionError(f"function '{name}' is not allowed "
                                  f"(allowed: {', '.join(sorted(FUNCTIONS))}, Piecewise)")
        args = [self.convert(a) for a in node.args]
        if any(isinstance(a, _CONDITIONS) for a in args):
            raise ExpressionError(f"{name}() takes numeric arguments, not a condition")
        arity = _ARITY.get(name, None if name in ("Min", "Max") else 1)
        if arity is not None and len(args) != arity:
            raise ExpressionError(f"{name}() takes {arity} argument(s), got {len(args)}")
        return _finite_real(FUNCTIONS[name](*args), node)

    def _piecewise(self, node: ast.Call):
        pieces = []
        for arg in node.args:
            if not isinstance(arg, ast.Tuple) or len(arg.elts) != 2:
                raise ExpressionError("Piecewise takes (expression, condition) pairs")
            value, cond = (self.convert(e) for e in arg.elts)
            if not isinstance(cond, _CONDITIONS):
                raise ExpressionError("Piecewise condition must be a comparison or True")
            pieces.append((value, cond))
        if not pieces:
            raise ExpressionError("Piecewise needs at least one (expression, condition) pair")
        # The pieces are taken to cover the domain: the last one is the default.
        pieces[-1] = (pieces[-1][0], sympy.true)
        return sympy.Piecewise(*pieces)


_NOT_FINITE = (sympy.zoo, sympy.nan, sympy.oo, -sympy.oo)


def _finite_real(result, node: ast.AST):
    """`result` if the operation that made it kept it finite and real (its operands were checked)."""
    if not isinstance(result, sympy.Expr):
        return result
    top = (result,) + result.args
    if any(a in _NOT_FINITE for a in top):
        raise ExpressionError(f"the expression divides by zero or is not finite: {ast.unparse(node)[:80]}")
    if any(a == sympy.I or (a.is_Pow and a.base.is_Number and a.base < 0 and not a.exp.is_Integer)
           for a in top):
        raise ExpressionError(f"the expression is not real: {ast.unparse(node)[:80]}")
    if not result.free_symbols:   # a constant: it must be a real number within double precision
        value = complex(result.evalf(30))
        if value.imag or not abs(value.real) <= MAX_MAGNITUDE:
            raise ExpressionError(f"the constant {ast.unparse(node)[:60]} is not real or beyond double precision")
    return result


def _describe(node: ast.AST) -> str:
    return {ast.Attribute: "attribute access", ast.Subscript: "subscript",
            ast.Lambda: "lambda", ast.Call: "call", ast.List: "list", ast.Dict: "dict",
            ast.BoolOp: "'and'/'or' (use & and |)", ast.Not: "'not'",
            ast.IfExp: "conditional expression", ast.Tuple: "tuple",
            ast.NamedExpr: "assignment expression"}.get(type(node), type(node).__name__)


def parse_expression(text: str | int | float, names: Mapping[str, sympy.Basic]) -> sympy.Basic:
    """Parse `text` into SymPy, allowing only the documented syntax.

    `names` maps every declared name to its SymPy value (a symbol, or for
    outputs possibly an expression).

    Example:
        >>> parse_expression("Max(x, 0)", {"x": symbol("x")})
        Piecewise((x, x >= 0), (0, True))
    """
    if isinstance(text, bool):
        raise ExpressionError("expected an expression, got a boolean")
    if isinstance(text, (int, float)):
        return number(text)
    if not isinstance(text, str):
        raise ExpressionError(f"expected an expression, got {type(text).__name__}")
    if len(text) > MAX_EXPRESSION_LENGTH:
        raise ExpressionError(f"expression is longer than {MAX_EXPRESSION_LENGTH} characters")
    if _nesting(text) > MAX_EXPRESSION_DEPTH:
        raise ExpressionError(f"expression is nested more than {MAX_EXPRESSION_DEPTH} levels deep")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ExpressionError(f"invalid expression syntax: {exc.msg}") from None
    except (RecursionError, MemoryError):
        raise ExpressionError(f"expression is nested more than {MAX_EXPRESSION_DEPTH} levels deep") from None
    nodes, depth = _tree_size(tree)
    if depth > MAX_EXPRESSION_DEPTH:
        raise ExpressionError(f"expression is nested more than {MAX_EXPRESSION_DEPTH} levels deep")
    if nodes > MAX_EXPRESSION_NODES:
        raise ExpressionError(f"expression has more than {MAX_EXPRESSION_NODES} terms and operators")
    try:
        return _Converter(names).convert(tree)
    except RecursionError:
        raise ExpressionError(f"expression is nested more than {MAX_EXPRESSION_DEPTH} levels deep") from None
    except (TypeError, ValueError) as exc:
        raise ExpressionError(f"invalid expression: {' '.join(str(exc).split())[:120]}") from None


def _nesting(text: str) -> int:
    """Bracket depth and the longest run of unary operators: both nest the syntax tree."""
    depth = deepest = run = longest = 0
    for ch in text:
        if ch in "([{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in ")]}":
            depth -= 1
        if ch in "+-~":
            run += 1
            longest = max(longest, run)
        elif not ch.isspace():
            run = 0
    return max(deepest, longest)


def _tree_size(tree: ast.AST) -> tuple[int, int]:
    """(node count, depth) of a syntax tree, without recursion."""
    count, deepest = 0, 0
    stack = [(tree, 1)]
    while stack:
        node, depth = stack.pop()
        count += 1
        deepest = max(deepest, depth)
        stack.extend((child, depth + 1) for child in ast.iter_child_nodes(node))
    return count, deepest
