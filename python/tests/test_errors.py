"""How the SDK names a federate's failures (auvsim_fed/errors.py, honours.py)."""

import os
import unittest

from auvsim_fed import errors, honours
from auvsim_fed.ocean import Ocean, _displacement


class Named(Ocean):
    def displace(self, m):
        return 0.0, 0.0


class Honest(Ocean):
    honours = frozenset({"current"})


def _broken():
    return {}["missing"]


class ErrorsTest(unittest.TestCase):
    def test_a_bug_in_user_code_names_its_type_file_and_line(self):
        try:
            _broken()
        except KeyError as e:
            text = errors.describe(e)
        line = _broken.__code__.co_firstlineno + 1
        self.assertIn("KeyError: 'missing'", text)
        self.assertIn(f"{os.path.abspath(__file__)}:{line}, in _broken", text)

    def test_the_sdks_own_errors_are_quoted_as_they_are(self):
        self.assertEqual(errors.describe(errors.ProtocolError("field `to` = 9")), "field `to` = 9")

    def test_a_hook_of_the_wrong_shape_names_its_definition(self):
        with self.assertRaises(errors.HookError) as c:
            _displacement(Named().displace, None)
        line = Named.displace.__code__.co_firstlineno
        self.assertIn(f"test_errors.py:{line}: Named.displace returned 2 values (0.0, 0.0)", str(c.exception))
        for bad, needle in [((float("nan"), 0.0, ""), "dx = nan"), ((0.0, "1", ""), "dy = '1'"),
                            ((0.0, 0.0, None), "note = None"), ([0.0, 0.0, ""], "list")]:
            with self.assertRaises(errors.HookError) as c:
                _displacement(lambda m, bad=bad: bad, None)
            self.assertIn(needle, str(c.exception))

    def test_a_current_in_force_must_be_honoured(self):
        gauss = {"current": {"model": "gaussian", "mean_x": 0.0, "mean_y": 0.0, "sd_x": 0.05, "sd_y": 0.0}}
        with self.assertRaises(errors.ScenarioKeyError) as c:
            honours.check("ocean", gauss, Named())
        self.assertIn("[current] (model gaussian, sd_x 0.05)", str(c.exception))
        honours.check("ocean", gauss, Honest())
        # Nothing in force: nothing to honour (a calm sea, a zero Gaussian; other roles).
        honours.check("ocean", {"current": {"model": "none"}}, Named())
        honours.check("ocean", {"current": {"model": "gaussian", "sd_x": 0.0}}, Named())
        honours.check("wifi", gauss, Named())
        with self.assertRaises(errors.ScenarioKeyError):
            honours.check("ocean", {"current": {"model": "scripted"}}, Named())

    def test_channel_faults_must_be_honoured_by_their_gate_only(self):
        plan = {"faults": [{"target": "satellite", "kind": "drop", "p": 0.5},
                           {"target": "wifi", "kind": "blackout", "at": 0, "until": 10}]}
        with self.assertRaises(errors.ScenarioKeyError) as c:
            honours.check("satellite", plan, Named())
        self.assertIn("[faults] (a satellite drop)", str(c.exception))
        with self.assertRaises(errors.ScenarioKeyError) as c:
            honours.check("wifi", plan, Named())
        self.assertIn("(a wifi blackout)", str(c.exception))
        honours.check("planner", plan, Named())
        with self.assertRaises(errors.ScenarioKeyError) as c:
            honours.check("planner", {"readings": {"eq5_hold": "satellite"}}, Named())
        self.assertIn("[readings] (eq5_hold", str(c.exception))
        honours.check("planner", {"readings": {"eq5_hold": "wifi"}}, Named())
        honours.check("satellite", {"faults": [{"target": "auv:1", "kind": "kill"}]}, Named())


if __name__ == "__main__":
    unittest.main()
