#!/usr/bin/python3
"""Fuzz the scenario parser of hil-launch (deploy/launcher/hil/scenario.py: load_scenario with the registry).

Property: any input either loads or is rejected with a ScenarioError whose message names the file; never
another exception (the checks of docs/scenario-format.md, "Checks", included). Inputs: the shipped scenarios
(deploy/scenarios and its faults/) and seeded mutations of them (byte flips, deletions,
duplicated lines, swapped values, type changes, codes by name), a bounded number of iterations (argument 1,
default 3000). The registry the codes and fault kinds are checked against: argument 2, default the build's
(build/share/hil/registry.json) when it exists, else the test fixture tests/deploy/registry_fixture.json.
"""
import random
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy/launcher"))
from hil.registry import Registry  # noqa: E402
from hil.scenario import ScenarioError, load_scenario  # noqa: E402


def mutate(text: str, rng: random.Random) -> str:
    lines = text.splitlines()
    op = rng.randrange(7)
    if op == 0 and text:
        i = rng.randrange(len(text))
        return text[:i] + chr(rng.randrange(1, 256)) + text[i + 1:]
    if op == 1 and lines:
        del lines[rng.randrange(len(lines))]
    elif op == 2 and lines:
        i = rng.randrange(len(lines))
        lines.insert(i, lines[i])
    elif op == 3 and lines:
        i = rng.randrange(len(lines))
        if "=" in lines[i]:
            k = lines[i].split("=", 1)[0]
            lines[i] = k + "= " + rng.choice(['"x"', "-1", "1e400", "[]", "{}", "true", '["a", 1]', "0", "nan"])
    elif op == 4 and lines:
        i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
    elif op == 5:
        lines.append(rng.choice(["[[fault]]", "[[assert]]", "kind = \"nope\"", "[unknown]", "[[process]]",
                                 "role = \"clock\"", "target = \"ghost\"", "at_s = -1", "host = \"mars\"",
                                 "code = \"actuator_gw.link_down\"", "code = \"nope.nothing\"", "code = 99999",
                                 "code = -9", "code = \"ok\"", "code = 1.5", "source = \"mpc\"",
                                 # the strict schema: unknown and misspelt keys, references, times, variables
                                 "durations_s = 1", "within_ms = 50", "until_s = 99", "until_s = \"{nope}\"",
                                 "at_s = 1e6", "fault = \"ghost\"", "process = \"ghost\"", "topic = \"plant/x\"",
                                 "dds_profiles = \"missing.xml\"", "dds_profiles = \"{root}/deploy/dds/profiles.xml\"",
                                 "value = \"{duration_s}\"", "min_severity = 7", "[host.h]", "address = \"10.9.0.1/24\"",
                                 "out = \"x\"", "[reference]", "parameters = [2, 3, 4]", "name = \"f\""]))
    elif op == 6 and text:
        i = rng.randrange(len(text))
        return text[:i]
    return "\n".join(lines) + "\n"


def main() -> int:
    iterations = int(sys.argv[1]) if len(sys.argv) > 1 else 3000
    built = ROOT / "build/share/hil/registry.json"
    registry_file = Path(sys.argv[2]) if len(sys.argv) > 2 else (
        built if built.exists() else ROOT / "tests/deploy/registry_fixture.json")
    registry = Registry.load(registry_file)
    rng = random.Random(20261213)
    # every scenario of deploy/scenarios and its faults/ (comparison files are hil-compare's, not scenarios)
    seeds = [t for t in (p.read_text() for p in sorted((ROOT / "deploy/scenarios").rglob("*.toml")))
             if "[comparison]" not in t]
    if not seeds:
        print("no scenarios to fuzz", file=sys.stderr)
        return 2
    loaded = rejected = 0
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "fuzz.toml"
        for it in range(iterations):
            text = rng.choice(seeds)
            for _ in range(rng.randrange(1, 4)):
                text = mutate(text, rng)
            path.write_text(text, errors="surrogateescape")
            try:
                load_scenario(path, registry)
                loaded += 1
            except ScenarioError as e:
                if str(path) not in str(e):
                    print(f"iteration {it}: error does not name the file: {e}", file=sys.stderr)
                    return 1
                rejected += 1
            except Exception as e:  # the property: nothing else escapes
                print(f"iteration {it}: {type(e).__name__}: {e}\n--- input ---\n{text}", file=sys.stderr)
                return 1
    print(f"{iterations} scenario inputs: {loaded} loaded, {rejected} rejected with a ScenarioError; 0 other errors "
          f"(registry {registry_file})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
