"""The CLI shell: version, help, one-line errors, no tracebacks unless -v."""

from plan_kg import __version__


def test_version(cli):
    code, out, _ = cli("--version")
    assert (code, out) == (0, f"plan-kg {__version__}\n")


def test_help_lists_commands(cli):
    code, out, _ = cli("--help")
    assert code == 0
    assert "plugins" in out


def test_unknown_command_is_one_error_line(cli):
    code, out, err = cli("no-such-command")
    assert code == 2
    assert err == "Error: No such command 'no-such-command'.\n"


def test_bad_option_is_one_error_line(cli):
    code, _, err = cli("plugins", "--no-such-option")
    assert code == 2
    assert err == "Error: No such option: --no-such-option\n"


def test_config_values_and_overrides(plan_kg_home):
    import pytest

    from plan_kg import config
    from plan_kg.errors import PlanKGError

    config.config_path().write_text("[plan]\nthreshold = 0.5\n", encoding="utf-8")
    assert config.setting("plan", "threshold", None, 0.7) == 0.5
    assert config.setting("plan", "threshold", 0.9, 0.7) == 0.9
    assert config.setting("plan", "steps", None, 20) == 20
    config.config_path().write_text("[plan\n", encoding="utf-8")
    with pytest.raises(PlanKGError, match="cannot read config file"):
        config.load_config()


def test_ctrl_c_is_one_error_line(cli):
    from plan_kg import plugins
    from plan_kg.hookspecs import hookimpl

    class Interrupting:
        @hookimpl
        def register_commands(self, register):
            def slow() -> None:
                raise KeyboardInterrupt

            register("slow", slow)

    plugins.register_plugin(Interrupting(), name="interrupting")
    try:
        code, _, err = cli("slow")
    finally:
        plugins.unregister_plugin("interrupting")
    assert (code, err) == (130, "Error: interrupted\n")


def test_verbose_shows_the_traceback(cli):
    code, _, err = cli("-v", "plan", "Watch TV", "--backend", "nope")
    assert code == 1
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith("Error: unknown backend 'nope'")


def test_every_product_setting_is_an_option_of_plan_with_its_declared_help(cli):
    from plan_kg.settings import STAGE_SETTINGS

    code, out, _ = cli("plan", "--help")
    assert code == 0
    words = " ".join(out.replace("│", " ").split())
    for stage, kind in STAGE_SETTINGS.items():
        for item in kind.declared(stage):
            flag = "--" + item.name.replace("_", "-")
            # Help text is wrapped in the table: compare its first words.
            assert (flag in words) != item.experiment, flag
            if not item.experiment:
                assert " ".join(item.help.split()[:3]) in words, item.name


def test_options_lists_every_setting_option_and_ablation(cli):
    import json

    from plan_kg.settings import ABLATIONS

    code, out, _ = cli("options", "--json")
    listed = json.loads(out)
    names = {(item["owner"], item["name"]): item for item in listed["options"]}
    assert code == 0 and names[("adaption", "top_k")]["default"] == 10
    assert names[("selector score", "width")]["help"] and names[("backend hf", "threads")]["default"] is None
    assert names[("selection", "skip_loops")]["experiment"] and not names[("subgraph", "hops")]["experiment"]
    assert listed["ablations"] == ABLATIONS and listed["presets"]["paper"]["selector"] == "generate"
    code, out, _ = cli("options")
    assert code == 0 and "repeat_penalty" in out and "no-domain-knowledge" in out


def test_settings_on_the_command_line_are_checked_before_any_model_loads(cli):
    # Each refused at once, in one line: nothing here loads a model.
    cases = [
        (("-o", "widht", "4"), "Error: backend 'hf' has no option 'widht'; its options: threads, device, reuse_cache"),
        (("-o", "hops", "two"), "Error: stage 'subgraph' option 'hops' must be int, got 'two'"),
        (("--top-k", "0"), "Error: top_k and concept_ratio must be at least 1"),
        (("--ablation", "no-such"), "Error: unknown ablation 'no-such'; choose from: no-adaption,"),
        (("--selector", "best"), "Error: unknown step selector 'best'; choose from: generate, score"),
        (("--preset", "paper", "-o", "width", "4"), "Error: unknown planner setting 'width'"),
    ]
    for args, message in cases:
        code, out, err = cli("plan", "Watch TV", *args)
        errors = [line for line in err.splitlines() if line.startswith("Error:")]
        assert (code, out) == (1, "") and len(errors) == 1 and errors[0].startswith(message), (args, err)
