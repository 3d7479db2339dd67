"""The registry of loop builders a file may name (ftcblocks.registry)."""

from __future__ import annotations

import pytest

from ftcblocks import registry
from ftcblocks.registry import (
    builder_aliases,
    builders,
    canonical_builder_name,
    get_builder,
    register_builder,
)


@pytest.fixture
def clean_registry(monkeypatch):
    monkeypatch.setattr(registry, "_BUILDERS", dict(registry._BUILDERS))
    monkeypatch.setattr(registry, "_ALIASES", dict(registry._ALIASES))


def test_paper_loop_is_registered_with_its_old_spellings():
    from ftcblocks.paper import paper_loop

    assert builders()["paper_loop"] == "ftcblocks.paper:paper_loop"
    assert builder_aliases("paper_loop") == [
        "ftcblocks.loop:paper_loop",
        "ftcblocks.paper:paper_loop",
    ]
    for name in ("paper_loop", *builder_aliases("paper_loop")):
        assert canonical_builder_name(name) == "paper_loop"
        assert get_builder(name) is paper_loop


@pytest.mark.parametrize("name", ["ftcblocks.cli:main", "os:system", "paper_lop", "", None, 3])
def test_anything_else_is_refused_with_the_registered_names(name):
    names = r"registered builder: fdi_study_loop, paper_loop \("
    with pytest.raises(ValueError, match=r"unknown loop builder .*" + names):
        get_builder(name)


def test_the_diagnosis_campaign_builder_is_registered():
    # analysis/campaigns/fdi*.toml name it.
    from ftcblocks.fault_cases import fdi_study_loop

    assert get_builder("ftcblocks.fault_cases:fdi_study_loop") is fdi_study_loop


def test_registering_is_one_line(clean_registry):
    def my_loop(**kwargs):
        return kwargs

    register_builder("my_loop", my_loop)
    assert get_builder("my_loop") is my_loop
    assert "my_loop" in builders()


@pytest.mark.parametrize(
    "name, builder, kwargs, match",
    [
        ("paper_loop", print, {}, "already registered as 'paper_loop'"),
        ("x", "os:system", {}, "must be 'ftcblocks.module:function'"),
        ("x", "ftcblocks.paper", {}, "must be 'ftcblocks.module:function'"),
        ("x", 3, {}, "must be callable"),
        ("", print, {}, "non-empty string"),
        ("x", print, {"aliases": ["paper_loop"]}, "already names another builder"),
    ],
)
def test_bad_registrations_are_refused(clean_registry, name, builder, kwargs, match):
    with pytest.raises(ValueError, match=match):
        register_builder(name, builder, **kwargs)


def test_replace_is_explicit(clean_registry):
    register_builder("paper_loop", print, replace=True)
    assert get_builder("paper_loop") is print
