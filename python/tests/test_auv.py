"""The Python AUV's parts that can be checked without a co-sim
(auvsim_fed/auv.py, plan.py, policies.py); its bytes against the Rust AUV
are checked in tests/federation.rs."""

import os
import unittest

from auvsim_fed import wire
from auvsim_fed.auv import Auv, refusals
from auvsim_fed.errors import HookError, ScenarioKeyError
from auvsim_fed.federate import Outbox, secs_to_us
from auvsim_fed.plan import TeamPlan
from auvsim_fed.policies import BuiltInPolicy, Connect, Constants, Goto, Policy, Situation, predicted_cost_s

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
TABLE1 = open(os.path.join(ROOT, "configs", "table1.plan"), encoding="utf-8").read()
CONSTANTS = {"speed_km_s": 0.00128, "wifi_range_km": 0.1, "satellite_cost_s": 600.0, "wifi_attempt_cost_s": 3.0,
             "max_wifi_wait_s": 300.0, "gps_tolerance_km": 0.001}


def scenario(plan=TABLE1, starts=((1.0, 3.0), (1.0, 3.0)), **replan):
    return {"constants": CONSTANTS, "team": {"start": [list(s) for s in starts]}, "plan": {"inline": plan},
            "replan": {"policies": ["R-GOTO", "R-SATELLITE"], "cost": "fixed", **replan}}


class PlanTest(unittest.TestCase):
    def test_table1_reads_as_the_rust_core_reads_it(self):
        # As shared/core/src/plan.rs's table1_parses_into_seven_rendezvous.
        plan = TeamPlan(TABLE1)
        self.assertEqual(len(plan.steps(1)), 15, "14 written steps and one implicit CONNECT before END")
        self.assertTrue(plan.steps(1)[13].implicit)
        self.assertEqual(len(plan.rendezvous), 7)
        self.assertEqual(plan.rendezvous[1].location[0], (8.0, 4.0))
        self.assertEqual(plan.rendezvous[0].location, [None, None])

    def test_rendezvous_are_numbered_by_lowest_member_then_group_then_order(self):
        text = ("AUV 1\nINITIAL\nCONNECT 2\nCONNECT 2 3\nEND\nAUV 2\nINITIAL\nCONNECT 1\nCONNECT 1 3\nEND\n"
                "AUV 3\nINITIAL\nGOTO 1 5\nCONNECT 1 2\nEND\n")
        plan = TeamPlan(text)
        self.assertEqual([r.members for r in plan.rendezvous], [[1, 2], [1, 2, 3]])
        self.assertEqual(plan.connect_index[(3, 2)], 1)
        self.assertEqual(plan.rendezvous[1].location, [None, None, (1.0, 5.0)])

    def test_rationales_print_as_rust_displays_them(self):
        plan = TeamPlan("AUV 1\nINITIAL\nGOTO 1 2; AT(1, 2.5); NEAR(1, 2, 0.25, 3)\nEND\n")
        self.assertEqual([str(r) for r in plan.steps(1)[1].rationales], ["AT(1, 2.5)", "NEAR(1, 2, 0.25, 3)"])


class TimeTest(unittest.TestCase):
    def test_seconds_round_half_away_from_zero_exactly(self):
        self.assertEqual(secs_to_us(100.0), 100_000_000)
        # 2^52 + 1 µs: floor(x + 0.5) would round up to 2^52 + 2 in floating point.
        self.assertEqual(secs_to_us(4503599627.370497), 2**52 + 1)
        self.assertEqual(secs_to_us(2.5e-6), 3)
        self.assertEqual(secs_to_us(float("nan")), wire.NEVER)
        self.assertEqual(secs_to_us(float("inf")), wire.NEVER)
        self.assertEqual(secs_to_us(-1.0), wire.NEVER)


def situation(position=(8.128, 4.0)):
    return Situation(1, "CANCONNECT", (8.0, 4.0), frozenset({2}), position, 1, 0, Constants(CONSTANTS))


class PolicyTest(unittest.TestCase):
    def test_predicted_costs_follow_the_programs_as_in_rust(self):
        # As shared/core/src/predict.rs's predictions_follow_the_programs.
        s, leg = situation(), 0.128 / 0.00128
        cost = {n: predicted_cost_s(BuiltInPolicy(n, ["CANCONNECT"]), s)
                for n in ("R-GOTO", "R-SATELLITE", "R-GOTO-SATELLITE", "R-CONNECT-GOTO")}
        self.assertAlmostEqual(cost["R-GOTO"], leg + 3.0, places=9)
        self.assertAlmostEqual(cost["R-SATELLITE"], 600.0 + leg + 3.0, places=9)
        self.assertAlmostEqual(cost["R-GOTO-SATELLITE"], leg + 600.0 + 3.0, places=9)
        self.assertAlmostEqual(cost["R-CONNECT-GOTO"], 2 * 3.0 + leg, places=9)

    def test_the_programs_are_the_rust_tables(self):
        s = situation()
        self.assertEqual(BuiltInPolicy("R-GOTO", ["CANCONNECT"]).program(s),
                         [Goto((8.0, 4.0)), Connect(frozenset({2}), 300_000_000)])
        self.assertEqual(BuiltInPolicy("R-CONNECT-GOTO", ["CANCONNECT"]).program(s)[0],
                         Connect(frozenset({2}), 3_000_000))


class StarTest(unittest.TestCase):
    def test_the_star_visits_five_points_farthest_first(self):
        # As shared/core/src/policy.rs's star_visits_five_points_on_the_circle_farthest_first.
        import math
        from auvsim_fed.policies import star_points
        c = (2.0, 3.0)
        pts = star_points(c, 0.1, 0.0, 0)
        every = [(c[0] + 0.1 * math.cos(math.tau * k / 5), c[1] + 0.1 * math.sin(math.tau * k / 5)) for k in range(5)]
        self.assertEqual([every.index(p) for p in pts], [0, 2, 4, 1, 3])

    def test_the_stream_is_pinned(self):
        # Values this port drew when its R-STAR-GOTO runs gave the Rust AUV's
        # bytes (tests/federation.rs): a change to chacha.py shows here first.
        from auvsim_fed import chacha
        r = chacha.Stream(1, 2, 3, chacha.STAR, 4)
        self.assertEqual((r.random_f64(), r.random_below(5)), (0.8830470339850044, 2))
        self.assertEqual(chacha.Stream(1, 0, 1, chacha.STAR, 0).next_u64(), 9315364104332375500)


class Wrongly(Policy):
    name = "R-GOTO"

    def program(self, s):
        return [Goto(s.target)]


class Empty(Policy):
    name = "EMPTY"

    def program(self, s):
        return []


class RefusalTest(unittest.TestCase):
    def test_what_the_python_auv_cannot_reproduce_is_refused_naming_the_key(self):
        self.assertIn("[replan] cost = \"cheapest\"", refusals(scenario(cost="cheapest"), "auv:1")[0])
        self.assertEqual(refusals(scenario(cost="learned"), "auv:1"), [])
        with self.assertRaises(ScenarioKeyError) as c:
            Auv(scenario(cost="learned"), 1)
        self.assertIn("auv.factory", str(c.exception))
        self.assertEqual(refusals(scenario(policies=["R-STAR-GOTO", "R-SATELLITE"]), "auv:1"), [])
        restart = dict(scenario(), faults=[{"kind": "restart", "target": "auv:2", "episode": 0, "at": 10.0}])
        self.assertEqual(refusals(restart, "auv:2"), [], "it plays its own restart")

    def test_a_custom_policy_with_a_built_in_name_is_refused(self):
        class Bad(Auv):
            custom_policies = (Wrongly(),)
        with self.assertRaises(HookError) as c:
            Bad(scenario(), 1)
        self.assertIn("a built-in policy's name", str(c.exception))


class SansIoTest(unittest.TestCase):
    """A lone AUV driven by hand: the first messages of Table I."""

    def test_begin_listens_for_the_partner_at_the_start(self):
        auv, out = Auv(scenario(), 1), Outbox(wire.auv_id(1), 0, True)
        out.begin_episode(0, 0)
        auv.begin_episode(0, out)
        [m] = out.messages
        self.assertEqual((m.to, m.body, wire.set_ids(m.partner), m.time_us), (wire.WIFI, wire.LISTEN, [2], 300_000_000))
        self.assertEqual([e.detail for e in out.trace_events], ["listening for auv:2 until 300.000000 s"])
        self.assertEqual([p["track"]["event"] for p in out.tracks], ["start", "listen"])
        self.assertEqual(auv.next_event(), None)

    def test_an_empty_program_is_named_with_its_policy(self):
        class E(Auv):
            custom_policies = (Empty(),)
        auv, out = E(scenario(), 1), Outbox(wire.auv_id(1), 0, True)
        out.begin_episode(0, 0)
        auv.begin_episode(0, out)
        expired = wire.WireEnvelope(body=wire.LISTEN_EXPIRED)
        with self.assertRaises(HookError) as c:
            auv.advance([expired], out)
        self.assertIn("Empty.program", str(c.exception))


class ListenBriefly(Policy):
    """Listens c_w where the AUV is: fails when nobody is in range."""

    name = "LISTEN-BRIEFLY"

    def program(self, s):
        return [Connect(s.partner, s.constants.cw_us)]


def expired():
    return wire.WireEnvelope(body=wire.LISTEN_EXPIRED, to=wire.auv_id(1))


def started(cls):
    auv, out = cls(scenario(), 1), Outbox(wire.auv_id(1), 0, True)
    out.begin_episode(0, 0)
    auv.begin_episode(0, out)
    return auv, out


class AlgorithmOneTest(unittest.TestCase):
    """A custom policy takes part in Algorithm 1 like a built-in one."""

    def test_a_custom_policy_runs_first_and_falls_through_to_the_next_on_failure(self):
        class A(Auv):
            custom_policies = (ListenBriefly(),)
        auv, out = started(A)
        auv.advance([expired()], out)  # the first CONNECT hears nobody: CANCONNECT fails (stage 2)
        texts = [(e.event, e.detail) for e in out.trace_events]
        self.assertIn(("algorithm1", "CANCONNECT failing; policies LISTEN-BRIEFLY, R-GOTO, R-SATELLITE"), texts)
        self.assertEqual(texts[-1], ("connect", "listening for auv:2 until 3.000000 s"))
        self.assertEqual(out.messages[-1].time_us, 3_000_000)
        auv.advance([expired()], out)  # its listen expires too: the next policy, R-GOTO
        texts = [(e.event, e.detail) for e in out.trace_events]
        self.assertIn(("policy_failed", "LISTEN-BRIEFLY did not restore CANCONNECT"), texts)
        self.assertIn(("policy", "running R-GOTO"), texts)
        self.assertEqual(auv.policy_runs, [0, 0, 2, 0, 0], "LISTEN-BRIEFLY counts as R-GOTO (its default)")
        self.assertEqual(auv.runs_by_name, {"LISTEN-BRIEFLY": 1, "R-GOTO": 1})
        modes = [p["track"]["mode"] for p in out.tracks if p["track"]["event"] == "policy"]
        self.assertEqual(modes, [{"policy": "R-GOTO"}, {"policy": "R-GOTO"}])

    def test_the_sort_hook_orders_algorithm_1(self):
        class ByName(Auv):
            custom_policies = (ListenBriefly(),)

            def sort(self, candidates, situation):  # asked again for the rest each time one is chosen
                return sorted(candidates, key=lambda p: p.name, reverse=True)
        auv, out = started(ByName)
        auv.advance([expired()], out)
        texts = [(e.event, e.detail) for e in out.trace_events]
        self.assertIn(("algorithm1", "CANCONNECT failing; policies R-SATELLITE, R-GOTO, LISTEN-BRIEFLY"), texts)
        self.assertIn(("policy", "running R-SATELLITE"), texts)
        self.assertEqual(out.messages[-1].body, wire.SAT_REQUEST)

    def test_the_predicted_sort_asks_a_policys_cost_else_walks_its_program(self):
        class Cheap(ListenBriefly):
            name = "CHEAP"

            def cost(self, s):
                return 0.0

        class Predicting(Auv):
            custom_policies = (ListenBriefly(), Cheap())
        auv = Predicting(scenario(cost="predicted"), 1)
        s = situation(position=(8.128, 4.0))
        # LISTEN-BRIEFLY's one listen is its last: c_w = 3 s; R-GOTO 100 s + 3 s; R-SATELLITE 600 + 100 + 3 s.
        self.assertEqual([p.name for p in auv.sort(auv.table, s)], ["CHEAP", "LISTEN-BRIEFLY", "R-GOTO", "R-SATELLITE"])
        fixed = Predicting(scenario(), 1)
        self.assertEqual([p.name for p in fixed.sort(fixed.table, s)],
                         ["LISTEN-BRIEFLY", "CHEAP", "R-GOTO", "R-SATELLITE"])

    def test_an_op_that_cannot_run_is_named_with_its_policy(self):
        class Nan(Policy):
            name = "NAN"

            def program(self, s):
                return [Goto((float("nan"), 0.0))]

        class Stranger(Policy):
            name = "STRANGER"

            def program(self, s):
                return [Connect(frozenset({9}), 1)]
        for policy, why in ((Nan(), "two finite numbers"), (Stranger(), "this team's other AUVs [2]")):
            class A(Auv):
                custom_policies = (policy,)
            auv, out = started(A)
            with self.assertRaises(HookError) as c:
                auv.advance([expired()], out)
            self.assertIn(f"{type(policy).__name__}.program returned", str(c.exception))
            self.assertIn(why, str(c.exception))

    def test_a_sort_that_drops_a_candidate_is_named(self):
        class Dropping(Auv):
            def sort(self, candidates, situation):
                return candidates[:1]
        auv, out = started(Dropping)
        with self.assertRaises(HookError) as c:
            auv.advance([expired()], out)
        self.assertIn("Dropping.sort returned", str(c.exception))


if __name__ == "__main__":
    unittest.main()
