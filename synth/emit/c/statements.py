"""Statement planning for generated C: named definitions, if/else groups, lazy CSE.

Turns ordered (name, expression) definitions and law expressions into C
statement lines.  Definitions that are a Piecewise over state conditions
(friction's x2 >= 0) are grouped by condition into one if/else, so each arm
computes only what it needs (one `exp`, not two).  Common subexpressions are
found with SymPy's `cse` per scope and each temporary is declared right
before its first use, after everything it depends on.

Example:
    >>> from synth.model.expressions import symbol
    >>> from synth.emit.c.printer import CPrinter
    >>> x, a = symbol("x"), symbol("a")
    >>> code = Scope(CPrinter({x: "x", a: "a"}), "double")
    >>> code.define([(a, (x + 1)**2 + (x + 1)**3)])
    >>> print("\\n".join(code.lines))
    const double t__0 = x + 1.0;
    const double a = (t__0*t__0*t__0) + (t__0*t__0);
"""
from __future__ import annotations

import heapq
import itertools
from typing import Sequence

import sympy

from synth.emit.c.printer import CPrinter

Defs = Sequence[tuple[sympy.Symbol, sympy.Expr]]


class Scope:
    """Accumulates C lines at one indentation; shares the temporary counter with sub-scopes."""

    def __init__(self, printer: CPrinter, real: str, indent: int = 0,
                 counter: itertools.count | None = None):
        self.printer = printer
        self.real = real
        self.indent = indent
        self.counter = counter if counter is not None else itertools.count()
        self.lines: list[str] = []

    def sub(self) -> "Scope":
        return Scope(self.printer, self.real, self.indent + 1, self.counter)

    def line(self, text: str) -> None:
        self.lines.append("    " * self.indent + text if text else "")

    def extend(self, scope: "Scope") -> None:
        self.lines.extend(scope.lines)

    def c(self, expr: sympy.Basic) -> str:
        return self.printer.doprint(expr)

    def assign(self, items: Sequence[tuple[str, sympy.Expr]], declare: Sequence[bool] | None = None,
               available: Defs = ()) -> None:
        """Emit `lhs = expr;` for each item with CSE over all of them.

        `available` are temporaries found earlier (by `hoist`) that the items may
        use; each is declared here, before its first use, only if it is used.
        """
        declare = declare or [True] * len(items)
        exprs = [e for _, e in items]
        temps = (f"t__{next(self.counter)}" for _ in itertools.count())
        replacements, reduced = sympy.cse(exprs, symbols=(sympy.Symbol(t, real=True) for t in temps),
                                          order="none")
        replacements, reduced = _numeric_temps_only(replacements, reduced)
        pending = dict(available)
        pending.update(replacements)
        rank = {sym: k for k, sym in enumerate(pending)}
        done: set[sympy.Symbol] = set()

        def need(expr: sympy.Basic) -> None:
            for s in sorted(expr.free_symbols & pending.keys(), key=rank.__getitem__):
                if s not in done:
                    need(pending[s])
                    done.add(s)
                    self.printer.names[s] = str(s)
                    self.line(f"const {self.real} {s} = {self.c(pending[s])};")

        for (lhs, _), expr, decl in zip(items, reduced, declare):
            need(expr)
            prefix = f"const {self.real} " if decl else ""
            self.line(f"{prefix}{lhs} = {self.c(expr)};")

    def declare(self, temps: Defs) -> None:
        """Declare temporaries (already in dependency order) as locals of this scope."""
        for sym, expr in temps:
            self.printer.names[sym] = str(sym)
            self.line(f"const {self.real} {sym} = {self.c(expr)};")

    def define(self, definitions: Defs) -> None:
        """Named definitions as locals; Piecewise ones grouped into if/else by condition."""
        plan = _plan(definitions)
        flat: list[tuple[str, sympy.Expr]] = []
        for item in plan:
            if isinstance(item, _Group):
                self.assign(flat)
                flat = []
                self._group(item)
            else:
                sym, expr = item
                flat.append((self.printer.names[sym], expr))
        self.assign(flat)

    def _group(self, group: "_Group") -> None:
        group = self._tested_values(group)
        for sym in group.members:
            self.line(f"{self.real} {self.printer.names[sym]};")
        for k, cond in enumerate(group.conditions):
            arm = self.sub()
            arm.assign([(self.printer.names[s], e) for s, e in zip(group.members, group.arms[k])],
                       [False] * len(group.members))
            if cond == sympy.true:
                self.line("} else {" if k else "{")
            else:
                self.line(f"{'} else if' if k else 'if'} ({_strip(self.c(cond))}) {{")
            self.extend(arm)
        self.line("}")


    def _tested_values(self, group: "_Group") -> "_Group":
        """A value both tested by a condition and taken by an arm (a Min's `a` in (a, a <= b)) computed
        once before the if, so the arm takes the very number the condition tested (an analyser such
        as Eva then knows the arm's value is within the bound, which it cannot see through two
        evaluations of the same expression)."""
        sides = []
        for cond in group.conditions:
            if isinstance(cond, sympy.core.relational.Relational):
                sides += [side for side in (cond.lhs, cond.rhs) if not side.is_Atom and not side.is_number]
        tested = [side for side in dict.fromkeys(sides) if any(value == side for arm in group.arms for value in arm)]
        if not tested:
            return group
        names = {}
        for side in tested:
            sym = sympy.Symbol(f"t__{next(self.counter)}", real=True)
            self.printer.names[sym] = str(sym)
            self.line(f"const {self.real} {sym} = {self.c(side)};")
            names[side] = sym
        return _Group(tuple(c.xreplace(names) for c in group.conditions), group.members,
                      [[names.get(v, v) for v in arm] for arm in group.arms])


def hoist(branches: Sequence[Sequence[sympy.Expr]], local: Sequence[set], prefix: str,
          before: Sequence[sympy.Expr] = ()):
    """Common subexpressions across branch scopes, and where each must be computed.

    `branches[n]` are the expressions of branch n and `local[n]` the symbols only
    that branch defines (already distinct between branches); `before` are
    expressions computed before the branches in any case.  Returns the
    temporaries to compute once before the branches (those `before` or the
    first branch needs, so nothing is wasted when the first branch succeeds),
    `before` rewritten over them, and per branch its expressions rewritten with
    the temporaries it still has to compute itself.

    Example:
        >>> from synth.model.expressions import symbol
        >>> a, b, k = symbol("a"), symbol("b"), symbol("k")
        >>> shared, _, per_branch = hoist([[a * k**2 + 1], [b * k**2 - 1]], [{a}, {b}], "h")
        >>> shared, per_branch[1][0]
        ([(h0, k**2)], [b*h0 - 1])
    """
    branches = [list(before)] + [list(exprs) for exprs in branches]
    local = [set()] + list(local)
    flat = [e for exprs in branches for e in exprs]
    names = (sympy.Symbol(f"{prefix}{k}", real=True) for k in itertools.count())
    replacements, reduced = sympy.cse(flat, symbols=names, order="none")
    replacements, reduced = _numeric_temps_only(replacements, reduced)
    table = dict(replacements)
    closure: dict[sympy.Symbol, set] = {}
    for sym, expr in replacements:
        inner = expr.free_symbols & table.keys()
        closure[sym] = inner.union(*(closure[t] for t in inner))
    users: dict[sympy.Symbol, set] = {sym: set() for sym in table}
    out, start = [], 0
    for n, exprs in enumerate(branches):
        part = reduced[start:start + len(exprs)]
        start += len(exprs)
        out.append(part)
        used = set().union(*(e.free_symbols & table.keys() for e in part))
        for sym in used.union(*(closure[t] for t in used)):
            users[sym].add(n)
    all_local = set().union(*local)
    shared: list[tuple[sympy.Symbol, sympy.Expr]] = []
    for sym, expr in replacements:
        inner_shared = all(t in dict(shared) for t in closure[sym])
        wanted = 0 in users[sym] or (1 in users[sym] and len(users[sym]) > 1)
        if wanted and inner_shared and not expr.free_symbols & all_local:
            shared.append((sym, expr))
    hoisted = dict(shared)
    per_branch = [[(sym, expr) for sym, expr in replacements if n in users[sym] and sym not in hoisted]
                  for n in range(len(branches))]
    return shared, out[0], [(out[n], per_branch[n]) for n in range(1, len(branches))]


def _strip(text: str) -> str:
    return text[1:-1] if text.startswith("(") and text.endswith(")") and _balanced(text[1:-1]) else text


def _balanced(text: str) -> bool:
    depth = 0
    for ch in text:
        depth += {"(": 1, ")": -1}.get(ch, 0)
        if depth < 0:
            return False
    return depth == 0


def _numeric_temps_only(replacements, reduced):
    """Put conditions that cse factored out back in place: temporaries are reals."""
    booleans = {}
    kept = []
    for sym, expr in replacements:
        expr = expr.xreplace(booleans)
        if isinstance(expr, sympy.logic.boolalg.Boolean):
            booleans[sym] = expr
        else:
            kept.append((sym, expr))
    if booleans:
        reduced = [e.xreplace(booleans) for e in reduced]
    return kept, reduced


class _Group:
    def __init__(self, conditions: tuple, members: list, arms: list):
        self.conditions = conditions
        self.members = members
        self.arms = arms


def _plan(definitions: Defs) -> list:
    """Definitions and groups in an order that respects dependencies."""
    index = {sym: k for k, (sym, _) in enumerate(definitions)}
    groups: dict[tuple, list[int]] = {}
    for k, (sym, expr) in enumerate(definitions):
        if isinstance(expr, sympy.Piecewise):
            groups.setdefault(tuple(c for _, c in expr.args), []).append(k)
    node_of = {k: ("d", k) for k in range(len(definitions))}
    for conds, members in groups.items():
        for k in members:
            node_of[k] = ("g", conds)
    deps: dict[tuple, set] = {}
    for k, (sym, expr) in enumerate(definitions):
        node = node_of[k]
        deps.setdefault(node, set())
        for s in expr.free_symbols:
            if s in index and node_of[index[s]] != node:
                deps[node].add(node_of[index[s]])
    order = _toposort(deps, {n: min(k for k, m in node_of.items() if m == n) for n in deps})
    if order is None:
        return list(definitions)
    plan = []
    for node in order:
        if node[0] == "d":
            plan.append(definitions[node[1]])
        else:
            members = groups[node[1]]
            syms = [definitions[k][0] for k in members]
            arms = [[definitions[k][1].args[j][0] for k in members] for j in range(len(node[1]))]
            plan.append(_Group(node[1], syms, arms))
    return plan


def _toposort(deps: dict, rank: dict) -> list | None:
    waiting = {n: set(d) for n, d in deps.items()}
    users: dict = {n: [] for n in deps}
    for n, ds in deps.items():
        for d in ds:
            users[d].append(n)
    ready = [(rank[n], k, n) for k, n in enumerate(deps) if not waiting[n]]
    heapq.heapify(ready)
    order = []
    seq = itertools.count(len(deps))
    while ready:
        _, _, n = heapq.heappop(ready)
        order.append(n)
        for u in users[n]:
            waiting[u].discard(n)
            if not waiting[u]:
                heapq.heappush(ready, (rank[u], next(seq), u))
    return order if len(order) == len(deps) else None
