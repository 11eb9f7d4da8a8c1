"""What a stored figure was measured at: the commit, uncommitted code, code changed since."""

import subprocess

from server.results.machine import code_changed_since, commit, machine


def git(repo, *args):
    return subprocess.run(["git", *args], cwd=repo, check=True, capture_output=True, text=True).stdout.strip()


def repo_with(tmp_path):
    git(tmp_path, "init", "-q")
    git(tmp_path, "config", "user.email", "t@example.org")
    git(tmp_path, "config", "user.name", "t")
    (tmp_path / "server").mkdir()
    (tmp_path / "server" / "a.py").write_text("x = 1\n")
    (tmp_path / "README.md").write_text("figures\n")
    git(tmp_path, "add", "-A")
    git(tmp_path, "commit", "-qm", "one")
    return git(tmp_path, "rev-parse", "--short", "HEAD")


def test_only_code_changes_make_a_figure_stale(tmp_path):
    first = repo_with(tmp_path)
    (tmp_path / "README.md").write_text("new figures\n")
    (tmp_path / "server" / "results").mkdir()
    (tmp_path / "server" / "results" / "render.py").write_text("# the renderer is not the measured code\n")
    git(tmp_path, "add", "-A")
    git(tmp_path, "commit", "-qm", "docs and the renderer")
    assert code_changed_since(tmp_path, first) is False
    (tmp_path / "server" / "a.py").write_text("x = 2\n")
    git(tmp_path, "commit", "-qam", "code")
    assert code_changed_since(tmp_path, first) is True
    assert code_changed_since(tmp_path, "0123456789abcdef") is None


def test_dirty_means_uncommitted_code_not_an_edited_readme(tmp_path):
    head = repo_with(tmp_path)
    (tmp_path / "README.md").write_text("edited\n")
    assert commit(tmp_path) == {"commit": head, "dirty": False}
    (tmp_path / "server" / "a.py").write_text("x = 3\n")
    assert commit(tmp_path) == {"commit": head, "dirty": True}


def test_machine_names_cpu_cores_ram_python():
    m = machine()
    assert m["cores"] >= 1 and m["cpu"] and m["python"].count(".") == 2
