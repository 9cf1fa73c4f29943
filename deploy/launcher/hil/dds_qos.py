"""The run's DDS profiles: the user's ([scenario] dds_profiles) or deploy/dds/profiles.xml, with [scenario]
dds_best_effort applied (docs/scenario-format.md, "DDS profiles").

profiles_source() says which file a run uses, check_profiles() checks it before anything starts (hil-launch,
cli.py: exit 2), best_effort_profiles() writes the run's copy with the best-effort topics (run.py).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

from . import ROOT
from .scenario import Scenario, ScenarioError, expand

DEFAULT_PROFILES = ROOT / "deploy" / "dds" / "profiles.xml"
NS = "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"
# The participant profile every process of a run uses (run.py sets HIL_DDS_PARTICIPANT_PROFILE to it: UDP only,
# no shared memory; idl/dds.cpp looks it up in the profiles file): a user's file must have it too.
RUN_PARTICIPANT_PROFILE = "hil_participant_udp"


def profiles_source(sc: Scenario, variables: dict) -> Path:
    """The profiles file of the run: [scenario] dds_profiles ({variables} expanded; a relative path is relative
    to the scenario file's directory), else deploy/dds/profiles.xml."""
    if not sc.dds_profiles:
        return DEFAULT_PROFILES
    p = Path(expand(sc.dds_profiles, variables, f"{sc.path}: [scenario].dds_profiles"))
    return p if p.is_absolute() else (Path(sc.path).resolve().parent / p)


def _parse(source: Path, where: str) -> ET.ElementTree:
    try:
        return ET.parse(source)
    except FileNotFoundError:
        raise ScenarioError(f"{where}.dds_profiles: {source}: no such file")
    except (ET.ParseError, OSError) as e:
        raise ScenarioError(f"{where}.dds_profiles: {source}: not a readable XML profiles file ({e})")


def _topic_profiles(tree: ET.ElementTree, topics: list[str], source: Path, where: str) -> list[ET.Element]:
    """The <qos> of the data_writer and data_reader profiles of `topics` (each needs both)."""
    found = {t: [] for t in topics}
    for kind in ("data_writer", "data_reader"):
        for el in tree.getroot().iter(f"{{{NS}}}{kind}"):
            topic = el.get("profile_name")
            if topic not in found:
                continue
            qos = el.find(f"{{{NS}}}qos")
            for tag in ("reliability", "durability"):
                if qos is None or qos.find(f"{{{NS}}}{tag}/{{{NS}}}kind") is None:
                    raise ScenarioError(f"{source}: profile {kind} '{topic}' has no <qos><{tag}><kind>")
            found[topic].append(qos)
    missing = [t for t, q in found.items() if len(q) < 2]
    if missing:
        raise ScenarioError(f"{where}.dds_best_effort: no data_writer and data_reader profile for "
                            f"{', '.join(missing)} in {source}")
    return [q for qs in found.values() for q in qs]


def check_profiles(source: Path, best_effort: list[str], where: str):
    """ScenarioError (file, key, reason) unless `source` is a Fast DDS profiles file with the run's participant
    profile and, for each topic of dds_best_effort, a data_writer and a data_reader profile with reliability
    and durability. `where`: "FILE: [scenario]"."""
    tree = _parse(source, where)
    root = tree.getroot()
    names = {el.get("profile_name") for el in root.iter(f"{{{NS}}}participant")}
    if RUN_PARTICIPANT_PROFILE not in names:
        raise ScenarioError(f"{where}.dds_profiles: {source} has no <participant profile_name="
                            f"\"{RUN_PARTICIPANT_PROFILE}\"> (hil-launch runs every process with it: UDP only, no "
                            f"shared memory; see deploy/dds/profiles.xml)"
                            + ("" if root.tag == f"{{{NS}}}profiles" or root.tag == f"{{{NS}}}dds" else
                               f"; its root element is {root.tag}, not Fast DDS's <profiles> in {NS}"))
    _topic_profiles(tree, best_effort, source, where)


def best_effort_profiles(source: Path, topics: list[str], target: Path) -> Path:
    """The profiles file `source` with the writer and reader profiles of `topics` made BEST_EFFORT and VOLATILE
    ([scenario] dds_best_effort: a real-time loop, where a late sample is only late and the acknowledgements of
    reliable delivery cost the user-mode guest's one CPU), written to `target`; every process of the run uses it.
    ScenarioError when a topic has no profile there."""
    ET.register_namespace("", NS)
    where = "[scenario]"
    tree = _parse(source, where)
    for qos in _topic_profiles(tree, topics, source, where):
        for tag, value in (("reliability", "BEST_EFFORT"), ("durability", "VOLATILE")):
            qos.find(f"{{{NS}}}{tag}/{{{NS}}}kind").text = value
    tree.write(target, xml_declaration=True, encoding="UTF-8")
    return target
