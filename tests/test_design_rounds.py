"""The rounds of `synth design`'s search (`design.search._search`) with their inputs under control:
each round minimizes over the simulated set, the sweep over every declared plant judges it, another
round follows where the sweep costs more than SWEEP_GAP times what the round saw, and the stable
round with the smallest sweep is what the search returns.  The search's own pieces are stand-ins
here (a stand-in `_Search` whose costs are tables) so that what is tested is the rule alone; the
searches on real plants are in test_robustness.py, test_random_design.py and `make bench` (the
design regression check: the reference's search against its record)."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from synth.design import search as S
from synth.errors import BuildError


def _run(sensors: bool, error: float):
    return SimpleNamespace(scenario=SimpleNamespace(sensors=("s",) if sensors else ()),
                           metrics={"max_abs_error": {"y": error}})


class _Runs:
    #: nominal runs: the scenario on sensors tracks 5 x worse than the one on the full state
    results = [_run(False, 1.0), _run(True, 5.0)]

    def __init__(self):
        self.traced = []

    def retrace(self, fields=None):
        self.traced.append(dict(fields or {}))
        return self.results


class _Searched:
    """A search whose z is one number k (the k-th round's result): `seen[k]` is what the simulated set
    shows at it, `swept[k]` the sweep over every declared plant, `stable[k]` its verdict."""

    def __init__(self, seen, swept, stable, start_cost=5.0):
        self.seen, self.sweeps, self.stable_of = seen, swept, stable
        self.k = 0
        self.bounds, self.swept, self.held, self.tuning, self.ranked = {}, {}, {}, {}, []
        self.evaluations = 0
        self.watched = 0
        self.start_cost = start_cost
        self.sweeps_at = []
        self.choice_start = []
        self.simulated = []

    # the pieces _search calls
    def start(self, given):
        return np.array([0.0])

    def minimize(self, z):
        self.k = int(z[0]) + 1
        return np.array([float(self.k)])

    def split(self, z):
        return [np.array([-float(z[0])])]

    def chosen(self, z):
        return {}

    def _fields_of(self, z):
        return {"k": float(z[0])}

    def cost(self, fields, pairs=None, known=None):
        return self.seen[int(fields["c0_y"]) - 1]

    def objective(self, z):       # the start is better than the given poles (a refinement starts there)
        return 1.0 if z[0] == 0.0 else 2.0

    def sweep(self, fields):
        self.sweeps_at.append(fields)
        if fields.get("c0_y", 9.0) == 9.0:      # the given poles (-9) and the start
            self.swept, self.swept_runs = {"a": self.start_cost}, {}
            return self.start_cost
        k = int(fields["c0_y"]) - 1
        self.swept, self.swept_runs = {"a": self.sweeps[k]}, {}
        return self.sweeps[k]

    def watch(self, cases):
        self.watched += 1

    def extras_text(self):
        return ""


@pytest.fixture
def rounds(monkeypatch):
    """_search on a stand-in: the poles of round k are (-k,) and their coefficient field c0_y is k."""
    state = {}

    def declared(runs, internal=False):
        k = state["search"].k
        ok = state["search"].stable_of[k - 1] if k else True
        return [SimpleNamespace(stable=ok, worst=0.9 if ok else 1.1, label=f"plant {k}", radius={"a": 0.9})]
    monkeypatch.setattr(S, "declared_cases", declared)
    monkeypatch.setattr(S, "_part", lambda c, names: c)
    monkeypatch.setattr(S, "round_poles", lambda p: tuple(p))
    monkeypatch.setattr(S, "poles_of", lambda v, r: [complex(v[0])])
    monkeypatch.setattr(S, "_fields", lambda poles, namers: {"c0_y": -poles["y"][0].real})

    def run(search, unstable=True):
        state["search"] = search
        given = {"y": (complex(-9.0),)}
        case = SimpleNamespace(stable=not unstable, worst=1.2, label="E = max", radius={"a": 1.2})
        return S._search(search, _Runs(), [("y", 1)], given, [case], [case] if unstable else [], ("n",),
                         ("a",), {})
    return run


def test_a_round_whose_sweep_matches_what_it_saw_ends_the_search(rounds):
    search = _Searched(seen=[1.0, 0.5, 0.4], swept=[1.05, 0.6, 0.5], stable=[True, True, True])
    poles, reason, costs = rounds(search)
    assert poles == {"y": (complex(-1.0),)} and costs == (5.0, 1.05)
    assert search.k == 1 and "to 1.05" in reason


def test_a_sweep_worse_than_the_round_saw_runs_another_round_and_the_best_sweep_is_kept(rounds):
    # round 1 saw 0.5 and swept 1.2 (a worst plant it had not simulated); round 2 sweeps 0.8 and
    # agrees with what it saw; round 3 is not run
    search = _Searched(seen=[0.5, 0.78, 0.1], swept=[1.2, 0.8, 0.1], stable=[True, True, True])
    poles, _, costs = rounds(search)
    assert search.k == 2 and poles == {"y": (complex(-2.0),)} and costs == (5.0, 0.8)


def test_a_later_round_that_sweeps_worse_does_not_replace_the_better_one(rounds):
    search = _Searched(seen=[0.5, 0.5, 0.5], swept=[0.9, 1.5, 1.4], stable=[True, True, True])
    runs_poles, _, costs = rounds(search)
    assert search.k == 3 and runs_poles == {"y": (complex(-1.0),)} and costs == (5.0, 0.9)


def test_an_unstable_round_joins_its_plants_to_the_critical_set_and_is_never_kept(rounds):
    search = _Searched(seen=[0.1, 0.7, 0.7], swept=[0.1, 0.72, 0.7], stable=[False, True, True])
    poles, _, costs = rounds(search)
    assert search.watched == 1 and poles == {"y": (complex(-2.0),)} and costs == (5.0, 0.72)


def test_no_stable_round_from_unstable_given_poles_is_a_located_refusal(rounds):
    search = _Searched(seen=[0.1] * 3, swept=[0.1] * 3, stable=[False] * 3)
    with pytest.raises(BuildError, match="no poles found that keep the sampled loop stable"):
        rounds(search)


def test_a_free_choice_keeps_the_given_poles_unless_a_round_gives_no_scenario_away(rounds):
    # stable given poles (a refinement): the bound of scenario a is its sweep at the given, 5.0;
    # round 1 sweeps 6 (worse: not kept), round 2 sweeps 3 (kept although round 1 had the gap)
    search = _Searched(seen=[1.0, 2.9, 1.0], swept=[6.0, 3.0, 1.0], stable=[True, True, True])
    poles, reason, costs = rounds(search, unstable=False)
    assert poles == {"y": (complex(-2.0),)} and costs == (5.0, 3.0) and reason.startswith("refined")
    search = _Searched(seen=[5.9, 1.0, 1.0], swept=[6.0, 3.0, 1.0], stable=[True, True, True])
    poles, reason, costs = rounds(search, unstable=False)
    assert poles == {"y": (complex(-9.0),)} and costs == (5.0, 5.0) and "kept" in reason


@pytest.fixture
def observer(monkeypatch):
    """_observer_choice with `_one` a stand-in that returns the second search's (poles, cost) or raises."""
    def choose(second, chains=None, results=None):
        chains = {"q_T_L_1": 1.0} if chains is None else chains
        monkeypatch.setattr(S, "_noise_groups", lambda law: {"disturbances": chains} if chains else {})
        monkeypatch.setattr(S, "declared_cases", lambda runs, internal=False: [])
        monkeypatch.setattr(S, "_fields", lambda poles, namers: {"c0_y": -poles["y"][0].real})
        calls = []

        def one(runs, outputs, cases, nominal, names, namers, given, free, where, free_model=False):
            calls.append(dict(runs.traced[-1]))
            if isinstance(second, Exception):
                raise second
            return {"y": (complex(-2.0),)}, "searched again", (50.0, second), 7, {"q_w": 3.0}
        monkeypatch.setattr(S, "_one", one)
        runs = _Runs()
        if results is not None:
            runs.results = results
        runs.names = ("a",)
        runs.law = SimpleNamespace(model=SimpleNamespace(controller=SimpleNamespace(poles={"y": (-9.0,)})))
        found = ({"y": (complex(-1.0),)}, "first", (60.0, 2.5), {"q_w": 1.0})
        out = S._observer_choice(runs, [("y", 1)], {}, ("n",), found, {})
        return out, calls, runs
    return choose


def test_a_faster_observer_is_kept_where_the_search_with_it_does_better_by_the_gain(observer):
    (poles, reason, costs, n, extras), calls, runs = observer(2.3)
    assert calls == [{"q_T_L_1": 10.0}]                 # the second search ran with the observer held
    assert poles == {"y": (complex(-2.0),)} and costs == (60.0, 2.3) and n == 7
    assert extras == {"q_T_L_1": 10.0, "q_w": 3.0} and reason.startswith("with the disturbance observer 10 x faster")
    assert runs.traced[-1] == {"q_T_L_1": 10.0, "q_w": 3.0, "c0_y": 2.0}     # the runs left at the choice


@pytest.mark.parametrize("second", [2.45, BuildError("no poles found")])
def test_an_observer_that_does_not_do_better_by_the_gain_leaves_the_first_design(observer, second):
    (poles, reason, costs, _, extras), _, runs = observer(second)
    assert poles == {"y": (complex(-1.0),)} and reason == "first" and costs == (60.0, 2.5)
    assert extras == {"q_w": 1.0} and runs.traced[-1] == {"q_w": 1.0, "c0_y": 1.0}


def test_a_model_without_a_disturbance_chain_has_no_observer_to_choose(observer):
    (poles, reason, costs, n, extras), calls, _ = observer(0.1, chains={})
    assert calls == [] and n == 0 and reason == "first" and extras == {"q_w": 1.0}


def test_where_the_estimator_does_not_limit_no_faster_observer_is_tried(observer):
    """The scenarios on sensors track within OBSERVER_LIMITS of those on the full state: the poles,
    not the estimator, limit, and the second search (as long as the first) is not run."""
    (poles, reason, _, n, _), calls, _ = observer(0.1, results=[_run(False, 1.0), _run(True, 2.9)])
    assert calls == [] and n == 0 and reason == "first" and poles == {"y": (complex(-1.0),)}
    assert S._estimation_limits([_run(False, 1.0), _run(True, 3.1)])
    assert not S._estimation_limits([_run(True, 3.1)])          # nothing on the full state to compare with
