"""CI runs the README's set-up commands as the README shows them (.ci/readme_commands.py)."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("readme_commands", ROOT / ".ci" / "readme_commands.py")
readme_commands = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(readme_commands)

_README = """# project

Some text, then a Python example that is not a set-up command:

```python
print("```bash")
```

~~~bash
# set up
python3 -m venv env && env/bin/pip install .

env/bin/tool run
~~~

```bash
echo a later block
```
"""


def test_the_first_bash_block_is_followed_whatever_it_says():
    assert readme_commands.readme_commands(_README) == [
        "python3 -m venv env && env/bin/pip install .", "env/bin/tool run"]
    changed = _README.replace("env/bin/tool run", "env/bin/tool check --all")
    assert readme_commands.readme_commands(changed)[1] == "env/bin/tool check --all"


@pytest.mark.parametrize("text, match", [
    ("# nothing\n\n```python\nx = 1\n```\n", "no fenced bash block"),
    ("```bash\n# only a comment\n\n```\n", "holds no command"),
    ("```bash\nmake\n", "never closed"),
])
def test_a_readme_without_commands_is_refused(text, match):
    with pytest.raises(ValueError, match=match):
        readme_commands.readme_commands(text)


def test_the_script_prints_the_readmes_two_commands_and_checks_their_count(tmp_path):
    script = ROOT / ".ci" / "readme_commands.py"
    proc = subprocess.run([sys.executable, str(script), "--count", "2", str(ROOT / "README.md")],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert len(lines) == 2 and all(line.startswith("python3 -m venv .venv && .venv/bin/pip install ") for line in lines)
    (tmp_path / "README.md").write_text(_README)
    proc = subprocess.run([sys.executable, str(script), "--count", "3", str(tmp_path / "README.md")],
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 1 and "holds 2 commands, not 3" in proc.stderr


def test_ci_runs_the_extracted_commands_not_a_copy_of_them():
    run = (ROOT / ".ci" / "run").read_text()
    assert "python3 .ci/readme_commands.py --count 2 README.md" in run
    for line in readme_commands.readme_commands((ROOT / "README.md").read_text()):
        assert line not in run                        # the set-up lines come only from the README
        assert line.split("&&")[1].strip() not in run  # nor their install steps
