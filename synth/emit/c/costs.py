"""Operation counts of the generated C: per function, the adds, muls, divisions, roots and
transcendental calls one call makes, read from the source text itself (as SymForce puts them in its
generated headers), so a change's cost shows in the diff of the header and the manifest.

What is counted, so the figures mean one thing on every model:
- floating and index arithmetic alike: a binary `+`/`-` (and `+=`, `-=`) is an add, `*` (`*=`) a
  mul, `/` (`/=`) a div; unary signs, `++`/`--`, comparisons and the loops' own control are not;
- a call of a function of the same source counts that function's operations (with its integer
  arguments bound, so `finite(x, 4)` runs its loop 4 times); `sqrt`/`cbrt` are roots, `exp`,
  `log`, `pow`, `tanh`, `sin`, ... transcendental calls (`fabs`, `fmin`, `copysign` are not counted);
- a `for` loop multiplies its body by its trip count where the bounds are integer constants
  (macros, literals, `static const int` tables, the enclosing loops' indices); a bound it cannot
  evaluate (a condition on data) counts the body once and the function is marked `bounded: False`;
- every arm of an `if` or `?:` is counted, but an arm that returns from the function counts once
  (the largest of them), not per iteration of a loop around it: the figures bound a call's work
  from above.

Example:
    >>> src = "#define N 3\\nstatic double sq(double v) { return v * v; }\\n" \\
    ...       "int f(double *y, const double *x) { int i; for (i = 0; i < N; ++i) { y[i] = sq(x[i]) / 2.0 + sqrt(x[i]); } return 0; }"
    >>> operation_counts(src)["f"]
    Counts(add=3, mul=3, div=3, root=3, transcendental=0, bounded=True)
"""
from __future__ import annotations

import re
from dataclasses import dataclass, fields

_TOKEN = re.compile(r"""
    (?P<number>(?:\d+\.\d*|\.\d+|\d+)(?:[eE][+-]?\d+)?[fFlLuU]*)
  | (?P<name>[A-Za-z_]\w*)
  | (?P<op>->|\+\+|--|\+=|-=|\*=|/=|<=|>=|==|!=|&&|\|\||<<|>>|[-+*/%<>=!&|^~?:;,.(){}\[\]])
""", re.VERBOSE)
_COMMENT = re.compile(r"/\*.*?\*/|//[^\n]*", re.DOTALL)
_DEFINE = re.compile(r"^\s*#\s*define\s+(\w+)\s+(.+?)\s*$", re.MULTILINE)
_DIRECTIVE = re.compile(r"^\s*#[^\n]*(?:\\\n[^\n]*)*", re.MULTILINE)

ROOTS = frozenset({"sqrt", "cbrt"})
TRANSCENDENTAL = frozenset({"exp", "expm1", "exp2", "log", "log1p", "log2", "log10", "pow", "sin", "cos", "tan",
                            "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh",
                            "erf", "erfc", "hypot", "lgamma", "tgamma"})
_TYPES = frozenset({"int", "double", "float", "void", "char", "unsigned", "long", "short", "const", "size_t"})
#: a token after which a sign or `*` is binary: the end of an operand
_OPERAND_END = re.compile(r"^(?:[A-Za-z_]\w*|[\d.]\S*|\)|\])$")
_KEYWORDS = frozenset({"return", "case", "else", "do", "sizeof", "if", "while", "for", "switch"})


@dataclass(frozen=True)
class Counts:
    """Operations of one call; `bounded` is False where a loop's trip count could not be read."""
    add: int = 0
    mul: int = 0
    div: int = 0
    root: int = 0
    transcendental: int = 0
    bounded: bool = True

    def __add__(self, other: Counts) -> Counts:
        return Counts(*(getattr(self, f.name) + getattr(other, f.name) for f in fields(self)[:-1]),
                      bounded=self.bounded and other.bounded)

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class _Function:
    params: tuple[str, ...]
    body: tuple[str, ...]


def _tokens(text: str) -> list[str]:
    return [m.group(0) for m in _TOKEN.finditer(text)]


def _library(name: str) -> str:
    """`sqrtf` -> `sqrt`: the float32 calls count as their double names."""
    return name[:-1] if name.endswith("f") and name[:-1] in ROOTS | TRANSCENDENTAL else name


class _Source:
    """The functions, integer macros and constant tables of one C source."""

    def __init__(self, source: str):
        text = _COMMENT.sub(" ", source)
        self.macros: dict[str, list[str]] = {m[1]: _tokens(m[2]) for m in _DEFINE.finditer(text)}
        toks = _tokens(_DIRECTIVE.sub(" ", text))
        self.functions: dict[str, _Function] = {}
        self.tables: dict[str, list[list[str]]] = {}
        self._top_level(toks)

    def _top_level(self, toks: list[str]) -> None:
        i = 0
        while i < len(toks):
            if toks[i] == "{":          # a function body or an initializer at the top level
                end = _matching(toks, i)
                if i > 0 and toks[i - 1] == ")":
                    open_ = _matching(toks, i - 1)
                    if open_ > 0 and re.match(r"[A-Za-z_]\w*$", toks[open_ - 1]):
                        params = _parameter_names(toks[open_ + 1:i - 1])
                        self.functions[toks[open_ - 1]] = _Function(tuple(params), tuple(toks[i + 1:end]))
                elif i > 1 and toks[i - 1] == "=" and toks[i - 2] == "]":
                    name = toks[_matching(toks, i - 2) - 1]
                    self.tables[name] = _split(toks[i + 1:end], ",")
                i = end + 1
            else:
                i += 1


_PAIRS = {"{": "}", "(": ")", "[": "]"}


def _matching(toks, i: int) -> int:
    """The index of the bracket that closes (or, for a closing one, opens) the one at `i`."""
    t = toks[i]
    partner, step = (_PAIRS[t], 1) if t in _PAIRS else ({v: k for k, v in _PAIRS.items()}[t], -1)
    depth = 0
    for j in range(i, len(toks) if step > 0 else -1, step):
        depth += (toks[j] == t) - (toks[j] == partner)
        if depth == 0:
            return j
    raise ValueError(f"unbalanced {t!r}")


def _statement(toks, i: int) -> tuple[tuple[str, ...], int]:
    """The statement that starts at `i` (a braced block's inside, or up to its `;`, a `for` or `if`
    with its own statement), and the index of its last token."""
    if toks[i] == "{":
        end = _matching(toks, i)
        return tuple(toks[i + 1:end]), end
    if toks[i] in ("for", "if", "while") and i + 1 < len(toks) and toks[i + 1] == "(":
        _, end = _statement(toks, _matching(toks, i + 1) + 1)
        if toks[i] == "if" and end + 1 < len(toks) and toks[end + 1] == "else":
            _, end = _statement(toks, end + 2)
        return tuple(toks[i:end + 1]), end
    depth = 0
    for j in range(i, len(toks)):
        depth += (toks[j] in "([{") - (toks[j] in ")]}")
        if toks[j] == ";" and depth == 0:
            return tuple(toks[i:j + 1]), j
    raise ValueError("a statement without its ';'")


def _split(toks, sep: str) -> list[list[str]]:
    parts, cur, depth = [], [], 0
    for t in toks:
        depth += t in "([{" and 1 or (t in ")]}" and -1 or 0)
        if t == sep and depth == 0:
            parts.append(cur)
            cur = []
        else:
            cur.append(t)
    if cur:
        parts.append(cur)
    return parts


def _parameter_names(toks) -> list[str]:
    names = []
    for part in _split(toks, ","):
        idents = [t for t in part if re.match(r"[A-Za-z_]\w*$", t) and t not in _TYPES]
        names.append(idents[-1] if idents else "")
    return names


class _Unknown(Exception):
    """An integer expression that depends on data."""


class _Counter:
    def __init__(self, source: _Source):
        self.src = source
        self._stack: list[str] = []
        self._names: dict[tuple, frozenset] = {}
        self._blocks: dict[tuple, tuple[Counts, Counts]] = {}

    def function(self, name: str, args: dict[str, int]) -> Counts:
        if name in self._stack:       # no recursion in generated C; never loop on one
            return Counts(bounded=False)
        self._stack.append(name)
        try:
            through, leaving = self.block(self.src.functions[name].body, dict(args))
            return through + leaving
        finally:
            self._stack.pop()

    def block(self, toks, env: dict[str, int]) -> tuple[Counts, Counts]:
        """(the operations of going through `toks`, those of the arms that return from the function:
        at most one of them runs, once, however many iterations enclose it).  The same tokens with
        the same values of the names they use count the same: remembered."""
        toks = tuple(toks)
        names = self._names.get(toks)
        if names is None:
            names = self._names[toks] = frozenset(toks)
        key = (toks, tuple(sorted((k, v) for k, v in env.items() if k in names)))
        if key not in self._blocks:
            self._blocks[key] = self._count(toks, env)
        return self._blocks[key]

    def _count(self, toks, env: dict[str, int]) -> tuple[Counts, Counts]:
        through, leaving = Counts(), Counts()
        i, n = 0, len(toks)
        while i < n:
            t = toks[i]
            if t in ("for", "if") and i + 1 < n and toks[i + 1] == "(":
                close = _matching(toks, i + 1)
                body, body_close = _statement(toks, close + 1)
                if t == "for":
                    loop_through, loop_leaving = self._loop(toks[i + 2:close], body, env)
                else:
                    cond, _ = self.block(toks[i + 2:close], env)
                    arm_through, arm_leaving = self.block(body, env)
                    if "return" in body:
                        loop_through, loop_leaving = cond, arm_through + arm_leaving
                    else:
                        loop_through, loop_leaving = cond + arm_through, arm_leaving
                through += loop_through
                leaving = _larger(leaving, loop_leaving)
                i = body_close + 1
                continue
            if t == "else" and i + 1 < n and toks[i + 1] != "if":
                body, body_close = _statement(toks, i + 1)
                arm_through, arm_leaving = self.block(body, env)
                if "return" in body:
                    leaving = _larger(leaving, arm_through + arm_leaving)
                else:
                    through, leaving = through + arm_through, _larger(leaving, arm_leaving)
                i = body_close + 1
                continue
            if t in ("+", "-", "*", "/") and i > 0 and _binary(toks[i - 1]) and not _declarator(toks, i):
                through += _OP[t]
            elif t in ("+=", "-=", "*=", "/="):
                through += _OP[t[0]]
            elif i + 1 < n and toks[i + 1] == "(" and re.match(r"[A-Za-z_]\w*$", t) and t not in _KEYWORDS:
                through += self._call(t, toks, i + 1, env)
            i += 1
        return through, leaving

    def _call(self, name: str, toks, open_: int, env) -> Counts:
        lib = _library(name)
        if lib in ROOTS:
            return Counts(root=1)
        if lib in TRANSCENDENTAL:
            return Counts(transcendental=1)
        if name not in self.src.functions:
            return Counts()
        args = _split(toks[open_ + 1:_matching(toks, open_)], ",")
        bound = {}
        for param, arg in zip(self.src.functions[name].params, args):
            try:
                bound[param] = self.integer(arg, env)
            except _Unknown:
                pass
        return self.function(name, bound)

    def _loop(self, header, body, env) -> tuple[Counts, Counts]:
        init, cond, step = (_split(header, ";") + [[], [], []])[:3]
        try:
            var, start = self._assignment(init, env)
            bound_op, limit = self._condition(var, cond, env)
            delta = self._step(var, step)
        except _Unknown:
            through, leaving = self.block(body, env)
            return through + Counts(bounded=False), leaving
        through, leaving, value, guard = Counts(), Counts(), start, 0
        while _holds(value, bound_op, self.integer(limit, {**env, var: value})) and guard < 1_000_000:
            once, leave = self.block(body, {**env, var: value})
            through, leaving = through + once, _larger(leaving, leave)
            value += delta
            guard += 1
        return through, leaving

    def _assignment(self, toks, env) -> tuple[str, int]:
        if len(toks) < 3 or toks[1] != "=":
            raise _Unknown
        return toks[0], self.integer(toks[2:], env)

    def _condition(self, var: str, toks, env):
        first = _split(toks, "&&")[0]     # `i < N && data` : the constant part bounds it
        if len(first) < 3 or first[0] != var or first[1] not in ("<", "<=", ">", ">="):
            raise _Unknown
        self.integer(first[2:], {**env, var: 0})     # evaluable at all?
        return first[1], first[2:]

    @staticmethod
    def _step(var: str, toks) -> int:
        if toks in (["++", var], [var, "++"]):
            return 1
        if toks in (["--", var], [var, "--"]):
            return -1
        raise _Unknown

    def integer(self, toks, env, depth: int = 0) -> int:
        """An integer constant expression of macros, literals, tables and loop indices."""
        if depth > 20:
            raise _Unknown
        out = []
        i = 0
        while i < len(toks):
            t = toks[i]
            if t in env:
                out.append(str(env[t]))
            elif t in self.src.macros:
                out.append(str(self.integer(self.src.macros[t], env, depth + 1)))
            elif t in self.src.tables and i + 1 < len(toks) and toks[i + 1] == "[":
                close = _matching(toks, i + 1)
                index = self.integer(toks[i + 2:close], env, depth + 1)
                table = self.src.tables[t]
                if not 0 <= index < len(table):
                    raise _Unknown
                out.append(str(self.integer(table[index], env, depth + 1)))
                i = close
            elif re.fullmatch(r"\d+[uU]?", t):
                out.append(t.rstrip("uU"))
            elif t in ("+", "-", "*", "(", ")"):
                out.append(t)
            elif t == "/":
                out.append("//")
            else:
                raise _Unknown
            i += 1
        return _arithmetic(out)


def _arithmetic(toks: list[str]) -> int:
    """Evaluate + - * // and parentheses over integers (a tiny precedence parser: no eval)."""
    pos = 0

    def expr() -> int:
        nonlocal pos
        value = term()
        while pos < len(toks) and toks[pos] in ("+", "-"):
            op = toks[pos]
            pos += 1
            value = value + term() if op == "+" else value - term()
        return value

    def term() -> int:
        nonlocal pos
        value = unary()
        while pos < len(toks) and toks[pos] in ("*", "//"):
            op = toks[pos]
            pos += 1
            rhs = unary()
            if op == "//" and rhs == 0:
                raise _Unknown
            value = value * rhs if op == "*" else value // rhs
        return value

    def unary() -> int:
        nonlocal pos
        if pos < len(toks) and toks[pos] == "-":
            pos += 1
            return -unary()
        if pos < len(toks) and toks[pos] == "(":
            pos += 1
            value = expr()
            if pos >= len(toks) or toks[pos] != ")":
                raise _Unknown
            pos += 1
            return value
        if pos < len(toks) and toks[pos].isdigit():
            pos += 1
            return int(toks[pos - 1])
        raise _Unknown

    if not toks:
        raise _Unknown
    value = expr()
    if pos != len(toks):
        raise _Unknown
    return value


def _larger(a: Counts, b: Counts) -> Counts:
    """Each operation's larger count of two arms (one of which runs)."""
    return Counts(*(max(getattr(a, f.name), getattr(b, f.name)) for f in fields(a)[:-1]),
                  bounded=a.bounded and b.bounded)


def _holds(value: int, op: str, limit: int) -> bool:
    return {"<": value < limit, "<=": value <= limit, ">": value > limit, ">=": value >= limit}[op]


def _binary(previous: str) -> bool:
    return previous not in _KEYWORDS and bool(_OPERAND_END.match(previous))


#: the type names the generated C declares pointers of (`<name>_real_t`, `_params_t`, `_state_t`)
_GENERATED_TYPE = re.compile(r"_(?:real|params|state)_t$")


def _declarator(toks, i: int) -> bool:
    """`const <name>_real_t *row = ...`: a `*` after a type name declares a pointer (a model's own
    name ending in `_t`, `v_t * k`, is not a type: it multiplies)."""
    return toks[i] == "*" and (toks[i - 1] in _TYPES or bool(_GENERATED_TYPE.search(toks[i - 1])))


_OP = {"+": Counts(add=1), "-": Counts(add=1), "*": Counts(mul=1), "/": Counts(div=1)}


def operation_counts(source: str, functions: tuple[str, ...] | None = None) -> dict[str, Counts]:
    """`{function: Counts}` of one call of each of `functions` (default: every function of the
    source that is not `static`) in the C text `source`."""
    src = _Source(source)
    if functions is None:
        exported = re.findall(r"^(?!static)[A-Za-z_][\w ]*?\b([A-Za-z_]\w*)\s*\(", _COMMENT.sub(" ", source),
                              re.MULTILINE)
        functions = tuple(f for f in dict.fromkeys(exported) if f in src.functions)
    counter = _Counter(src)
    return {f: counter.function(f, {}) for f in functions}


def cost_lines(counts: dict[str, Counts]) -> list[str]:
    """The header comment's table of `counts` (each line after its leading " *")."""
    lines = ["", " Operations per call, counted in the generated source (synth.emit.c.costs): add counts",
             " + and -, a loop's body counts once per iteration, every arm of a branch counts (an arm that",
             " returns, once): an upper bound of the work, not a timing.",
             f"   {'function':<40}{'add':>7}{'mul':>7}{'div':>7}{'root':>7}{'transc':>7}"]
    for function, c in counts.items():
        lines.append(f"   {function:<40}{c.add:>7}{c.mul:>7}{c.div:>7}{c.root:>7}{c.transcendental:>7}"
                     + ("" if c.bounded else "  (a loop bounded by data: its body counted once)"))
    return lines
