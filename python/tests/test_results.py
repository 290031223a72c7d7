"""auvsim_fed.results: runs through the CLI and reads the out folder as
DataFrames (needs the release build: cargo build --release --workspace)."""

import pathlib
import tempfile
import unittest

from auvsim_fed import results

REPO = pathlib.Path(__file__).resolve().parents[2]


class ResultsTest(unittest.TestCase):
    def test_a_run_loads_as_dataframes_matching_its_files(self):
        with tempfile.TemporaryDirectory() as tmp:
            r = results.run(REPO / "configs" / "default.toml", episodes=3, out=pathlib.Path(tmp) / "run")
            ep = r.episodes
            self.assertEqual(len(ep), 3)
            self.assertEqual(list(ep.episode), [0, 1, 2])
            # The same numbers as the file, not a re-computation.
            first = (r.folder / "episodes.csv").read_text().splitlines()[1].split(",")
            self.assertAlmostEqual(ep.team_completion_s[0], float(first[2]), places=6)
            self.assertEqual(r.summary.episodes[0], 3)
            self.assertIn("vehicle", r.tracks.columns)
            self.assertIn("clock", set(r.processes.name))
            self.assertIn("grant", set(r.services.name))
            # An out folder written earlier loads the same way.
            self.assertTrue(results.load(r.folder).episodes.equals(ep))

    def test_an_experiment_loads_its_summary(self):
        with tempfile.TemporaryDirectory() as tmp:
            e = results.experiment(REPO / "configs" / "experiments" / "fig4-satellite-cost.toml", runs=2,
                                   transport="inproc", out=pathlib.Path(tmp) / "fig4")
            s = e.summary
            self.assertTrue({"policy", "value", "mean_s", "sd_s"} <= set(s.columns))
            self.assertEqual(set(s.runs), {2})
            self.assertEqual(len(e.episodes), e.summary_json["episodes"])

    def test_refused_input_raises_with_the_clis_message(self):
        with tempfile.TemporaryDirectory() as tmp:
            with self.assertRaises(results.AuvsimError) as c:
                results.run(episodes=0, out=pathlib.Path(tmp) / "bad")
            self.assertEqual(c.exception.code, 2)
            self.assertIn("episodes", c.exception.message)

    def test_a_folder_whose_rows_disagree_with_its_count_is_an_error(self):
        with tempfile.TemporaryDirectory() as tmp:
            r = results.run(episodes=2, transport="inproc", out=pathlib.Path(tmp) / "run")
            csv = r.folder / "episodes.csv"
            csv.write_text("\n".join(csv.read_text().splitlines()[:-1]) + "\n")  # one row lost
            with self.assertRaises(ValueError):
                r.episodes


if __name__ == "__main__":
    unittest.main()
