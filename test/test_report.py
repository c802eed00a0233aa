"""nao-cpg report on a folder where stages did not run: it says which, and invents nothing."""
from nao_cpg.stages.report import write_report


def test_a_folder_without_stage_outputs_reports_them_as_not_run(tmp_path):
    r = write_report(tmp_path, log=lambda *_: None)
    text = r.path.read_text()
    assert r.missing == ["record", "learn", "walk", "ga", "walk --tuned", "terrain", "push"]
    assert r.headline == {} and r.gif is None
    assert "Not run (no output in this folder): record, learn, walk, ga, walk --tuned, terrain, push." in text
    assert "| CPG walk distance" not in text and "## The GA" not in text
