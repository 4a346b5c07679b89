"""What a sweep task computes after its goto (sim/sweep/tasks.py): the path metrics apart from
the run's result. Fast: a hand-made map graph, no simulator."""

from __future__ import annotations

import types

import networkx as nx
import numpy as np
import pytest

from sim.sweep.tasks import path_metrics, taught_path
from topo_nav.errors import DegenerateInputError, InputError


class _Map:
    """The two methods of a TopoMap the metrics use: ``nodes()`` (id, gt_pose) and ``graph()``."""

    def __init__(self, poses: dict[int, tuple[float, float, float]], edges) -> None:
        self._nodes = [types.SimpleNamespace(id=i, gt_pose=p) for i, p in poses.items()]
        self._graph = nx.Graph()
        self._graph.add_nodes_from(poses)
        for a, b in edges:
            self._graph.add_edge(a, b, cost=1.0)

    def nodes(self):
        return self._nodes

    def graph(self):
        return self._graph


POSES = {0: (0.0, 0.0, 0.0), 1: (1.0, 0.0, 0.0), 2: (2.0, 0.0, 0.0), 3: (2.0, 5.0, 0.0)}
DRIVEN = np.array([[0.0, 0.1], [1.0, 0.1], [2.0, 0.1]])


def test_connected_map_gives_the_metrics():
    m = _Map(POSES, [(0, 1), (1, 2), (2, 3)])
    out = path_metrics(m, (0.0, 0.0), 2, DRIVEN)
    assert out["path_note"] is None
    assert out["lateral_rmse"] == pytest.approx(0.1)  # parallel 0.1 m off the taught 0 -> 2
    assert out["ndtw"] == pytest.approx(np.exp(-0.1 / 0.25))
    assert out["taught_path"][0] == [0.0, 0.0] and out["taught_path"][-1] == [2.0, 0.0]


def test_a_kidnapped_run_is_measured_leg_by_leg_against_the_path_from_where_it_was_set_down():
    # driven 0.1 m beside 0 -> 1, carried to (2.1, 4.9) near node 3, then 0.1 m beside 3 -> 2
    m = _Map(POSES, [(0, 1), (1, 2), (2, 3)])
    driven = np.array([[0.0, 0.1], [0.5, 0.1], [1.0, 0.1], [2.1, 4.9], [2.1, 2.5], [2.1, 0.0]])
    out = path_metrics(m, (0.0, 0.0), 2, driven, set_down=((2.1, 4.9),))
    assert out["lateral_rmse"] == pytest.approx(0.1)
    # joined, the carrying counts as driven (metres off the route 0 -> 2), and so does the
    # leg down from node 3
    joined = path_metrics(m, (0.0, 0.0), 2, driven)["lateral_rmse"]
    assert joined > 1.0
    # the taught path and nDTW stay the run's start's
    assert out["taught_path"][0] == [0.0, 0.0] and out["taught_path"][-1] == [2.0, 0.0]
    assert out["ndtw"] == path_metrics(m, (0.0, 0.0), 2, driven)["ndtw"]


def test_a_short_step_is_no_carrying():
    from sim.sweep.metrics import CARRY_STEP, split_at_carryings

    p = np.array([[0.0, 0.0], [0.05, 0.0], [0.05 + CARRY_STEP + 0.01, 0.0], [3.0, 0.0]])
    assert [len(leg) for leg in split_at_carryings(p, 1)] == [2, 2]
    assert [len(leg) for leg in split_at_carryings(p, 2)] == [2, 1, 1]
    assert [len(leg) for leg in split_at_carryings(p[:2], 1)] == [2]  # no step that long


def test_disconnected_map_keeps_the_run_and_says_why():
    # node 3 is on its own (a loop closure that failed): no taught path from 0 to 3
    m = _Map(POSES, [(0, 1), (1, 2)])
    with pytest.raises(DegenerateInputError):
        taught_path(m, (0.0, 0.0), 3)
    out = path_metrics(m, (0.0, 0.0), 3, DRIVEN)
    assert out["lateral_rmse"] is None and out["ndtw"] is None and out["taught_path"] == []
    assert out["path_note"].startswith("no taught path to compare with: DegenerateInputError")
    assert out["driven_path"] == DRIVEN.tolist()


def test_a_record_carries_the_runs_conditions_before_it_runs():
    from sim.sweep.cases import parse_cases
    from sim.sweep.tasks import base_record

    (case,) = parse_cases({"case": [{"id": "a", "world": "office", "routes": "1.5,1.5;3,1.5",
                                     "run": [{"name": "k", "kidnap": "12.0", "lighting": "dusk",
                                              "obstacles": "2,1,0.2", "camera": "noise=3"}]}]})
    rec = base_record(case, case.runs[0], "key", "v")
    assert (rec["condition"], rec["lighting"], rec["kidnap"], rec["obstacles"], rec["camera"]) \
        == ("kidnap", "dusk", ["12"], ["2,1,0.2"], "noise=3")
    # not run yet: no verdict of the navigator, no kidnapping done
    assert (rec["reached"], rec["false_success"], rec["bumps"], rec["kidnaps"]) == (
        None, None, None, [])


def test_following_leaves_the_obstacle_phases_out():
    # 0.1 m beside 0 -> 1, a detour 1 m out round an obstacle, then 0.1 m beside 1 -> 2
    m = _Map(POSES, [(0, 1), (1, 2), (2, 3)])
    driven = np.array([[0.0, 0.1], [0.5, 0.1], [0.8, 0.1], [0.9, 1.0], [1.2, 1.0], [1.4, 0.1],
                       [2.0, 0.1]])  # fmt: skip
    labels = ["follow", "follow", "back_off", "detour", "detour", "follow"]
    out = path_metrics(m, (0.0, 0.0), 2, driven, labels=labels)
    assert out["follow_lateral_rmse"] == pytest.approx(0.1)
    assert out["lateral_rmse"] > 0.3  # the detour counts in the whole path's figure
    assert path_metrics(m, (0.0, 0.0), 2, driven)["follow_lateral_rmse"] is None  # no labels


def test_following_is_cut_at_a_carrying_too():
    # the kidnapped run of the test above, followed throughout: following is its legs
    m = _Map(POSES, [(0, 1), (1, 2), (2, 3)])
    driven = np.array([[0.0, 0.1], [0.5, 0.1], [1.0, 0.1], [2.1, 4.9], [2.1, 2.5], [2.1, 0.0]])
    out = path_metrics(m, (0.0, 0.0), 2, driven, set_down=((2.1, 4.9),), labels=["follow"] * 5)
    assert out["follow_lateral_rmse"] == pytest.approx(0.1)


def test_following_pieces_are_the_runs_of_points_outside_the_obstacle_phases():
    from sim.sweep.metrics import following_pieces

    p = np.zeros((6, 2))
    assert following_pieces(p, ["dock", "back_off", "detour", "follow", "align"]) == [(0, 2),
                                                                                       (4, 6)]
    assert following_pieces(p, ["detour"] * 5) == []
    assert following_pieces(p, ["retrace", "follow", "follow", "follow", "recheck"]) == [(2, 5)]
    with pytest.raises(InputError, match="expected 5 cycle labels for 6 positions, got 4"):
        following_pieces(p, ["follow"] * 4)
