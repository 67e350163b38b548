//! Config files: every shipped config parses and validates; unknown keys, wrong types and
//! out-of-range values are one message naming the field (and the file).

mod common;

use common::set_key as set;
use vec_train::agents::Algorithm;
use vec_train::config::{ConfigError, TrainConfig};
use vec_train::explore::StrategyConfig;

fn load_default() -> String {
    std::fs::read_to_string(common::config("default.toml")).expect("configs/default.toml")
}

/// `check` as for a file the user wrote (`--config`): keys the run would not use are refused.
fn check_user(text: &str) -> Result<TrainConfig, ConfigError> {
    let c = TrainConfig::parse_user("test.toml", text)?;
    c.validate("test.toml")?;
    Ok(c)
}

fn check(text: &str) -> Result<TrainConfig, ConfigError> {
    let c = TrainConfig::parse("test.toml", text)?;
    c.validate("test.toml")?;
    Ok(c)
}

#[test]
fn shipped_configs_parse_validate_and_carry_the_papers_parameters() {
    for (file, want) in [
        ("default.toml", "rbe-softmax"),
        ("acrobot-rb-dqn.toml", "rbe-softmax"),
        ("acrobot-dqn-epsilon-greedy.toml", "epsilon-greedy"),
        ("acrobot-dqn-softmax.toml", "softmax"),
    ] {
        let path = common::config(file);
        let c = TrainConfig::load(&path).unwrap_or_else(|e| panic!("{e}"));
        c.validate(file).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.strategy.name(), want, "{file}");
        assert_eq!(c.env, "Acrobot-v1");
        assert_eq!(
            c.eval_episodes, 50,
            "{file}: the paper's 50 evaluation episodes"
        );
        match &c.strategy {
            StrategyConfig::RbeSoftmax(p) => {
                assert_eq!((p.tau_mt, p.tau_lt, p.tau), (2.0, 2.0, 5.0), "{file}")
            }
            StrategyConfig::EpsilonGreedy {
                epsilon,
                decay_steps,
                ..
            } => assert_eq!((*epsilon, *decay_steps), (0.1, 0), "{file}"),
            StrategyConfig::Softmax { tau } => assert_eq!(*tau, 5.0, "{file}"),
            o => panic!("{file}: {o:?}"),
        }
    }
}

#[test]
fn unknown_keys_are_named_with_the_file() {
    let base = load_default();
    let top = format!("gama = 0.9\n{base}");
    let e = check(&top).unwrap_err().to_string();
    assert!(
        e.contains("test.toml") && e.contains("unknown field `gama`"),
        "{e}"
    );
    let dqn = base.replace("[dqn]\n", "[dqn]\nlearning_rat = 0.1\n");
    let e = check(&dqn).unwrap_err().to_string();
    assert!(e.contains("unknown field `learning_rat`"), "{e}");
    let strat = base.replace("[strategy]\n", "[strategy]\ntau_mid = 2.0\n");
    let e = check(&strat).unwrap_err().to_string();
    assert!(e.contains("tau_mid"), "{e}");
}

/// TOML's own errors are one line with the place, and the key where the message alone does not
/// say which ("duplicate key").
#[test]
fn a_key_given_twice_is_named_with_its_line() {
    let base = load_default();
    let twice = base.replacen("\nseed = ", "\nseed = 1\nseed = ", 1);
    assert_ne!(twice, base);
    let line = twice
        .lines()
        .position(|l| l.starts_with("seed = "))
        .unwrap()
        + 2;
    let e = check(&twice).unwrap_err().to_string();
    assert!(
        e.contains(&format!("line {line}, column 1: duplicate key `seed`")),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1, "{e}");
}

/// A `[strategy]` key of the wrong type, or one the strategy does not take, is named with its
/// own line (toml alone points at the table's header), the first in the file's order.
#[test]
fn a_bad_strategy_key_is_named_with_its_line() {
    let base = load_default();
    let line_of = |text: &str, key: &str| {
        text.lines()
            .position(|l| l.starts_with(&format!("{key} =")))
            .unwrap()
            + 1
    };
    // Softmax takes τ alone: RBE-Softmax's τ_MT, written before τ_LT and θ, is named.
    for (key, value, named, why) in [
        (
            "theta",
            "\"0.1\"",
            "theta",
            "invalid type: string \"0.1\", expected f32",
        ),
        (
            "strategy",
            "\"softmax\"",
            "tau_mt",
            "unknown field `tau_mt`, expected `tau`",
        ),
    ] {
        let text = set(&base, key, value);
        let e = check(&text).unwrap_err().to_string();
        let want = format!("line {}: [strategy] {named}: {why}", line_of(&text, named));
        assert!(e.contains(&want), "{e}");
    }
}

#[test]
fn wrong_types_are_errors() {
    let e = check(&set(&load_default(), "num_envs", "\"many\""))
        .unwrap_err()
        .to_string();
    assert!(e.contains("num_envs") || e.contains("invalid type"), "{e}");
}

#[test]
fn out_of_range_values_name_the_field_and_range() {
    let base = load_default();
    let cases = [
        ("gamma", "1.5", "dqn.gamma = 1.5 is outside [0, 1]"),
        ("gamma", "-0.1", "dqn.gamma = -0.1 is outside [0, 1]"),
        ("tau", "0.0", "strategy.tau = 0 must be > 0"),
        ("tau", "-2.0", "strategy.tau = -2 must be > 0"),
        ("theta", "1.0", "strategy.theta = 1 is outside [0, 1)"),
        // Below 1 the trace of Eq. 3 grows geometrically and ε becomes NaN mid-run.
        ("tau_mt", "0.5", "strategy.tau_mt = 0.5 must be ≥ 1"),
        ("tau_lt", "0.25", "strategy.tau_lt = 0.25 must be ≥ 1"),
        ("theta", "-0.5", "strategy.theta = -0.5 is outside [0, 1)"),
        ("num_envs", "0", "num_envs = 0 must be ≥ 1"),
        (
            "buffer_size",
            "50",
            "dqn.buffer_size = 50 is smaller than dqn.batch_size",
        ),
        ("learning_rate", "0.0", "dqn.learning_rate = 0 must be"),
        // Values a TOML float holds and the learner's f32 does not: 1/τ overflows, ε rounds to
        // 0, δ to infinity (each a NaN at the first update or the first sample).
        (
            "tau",
            "1e-40",
            "strategy.tau = 1e-40 is too small: 1/tau overflows f32",
        ),
        (
            "adam_eps",
            "1e-50",
            "dqn.adam_eps = 1e-50 is outside the learner's f32 range",
        ),
        (
            "huber_delta",
            "1e300",
            "dqn.huber_delta = 1e300 is outside the learner's f32 range",
        ),
        (
            "env",
            "\"CartPole-v1\"",
            "unknown environment id `CartPole-v1`",
        ),
    ];
    // A top-level key the shipped file leaves out (the env's own time limit applies).
    let with_limit = |v: &str| {
        base.replacen(
            "env = \"Acrobot-v1\"",
            &format!("env = \"Acrobot-v1\"\nmax_episode_steps = {v}"),
            1,
        )
    };
    let e = check(&with_limit("0")).unwrap_err().to_string();
    assert!(e.contains("max_episode_steps = 0 must be ≥ 1"), "{e}");
    let e = check(&with_limit("100001")).unwrap_err().to_string();
    assert!(
        e.contains("max_episode_steps = 100001 is more than 100000"),
        "{e}"
    );
    check(&with_limit("100000")).unwrap();
    let c = check(&with_limit("200")).unwrap();
    assert_eq!(c.env_options().max_episode_steps, Some(200));
    assert_eq!(check(&base).unwrap().env_options().max_episode_steps, None);
    for (key, value, want) in cases {
        let e = check(&set(&base, key, value)).unwrap_err();
        assert!(matches!(e, ConfigError::Invalid { .. }), "{key}: {e}");
        let m = e.to_string();
        assert!(
            m.contains(want) && m.contains("test.toml"),
            "{key} = {value}: {m}"
        );
    }
}

fn lunar(name: &str) -> String {
    std::fs::read_to_string(common::config(name)).expect("lunar config")
}

#[test]
fn shipped_ddpg_configs_carry_the_papers_table_2_parameters() {
    for (file, want) in [
        ("lunar-rb-ddpg.toml", "rbe-softmax"),
        ("lunar-ddpg-epsilon-greedy.toml", "epsilon-greedy"),
        ("lunar-ddpg-softmax.toml", "softmax"),
    ] {
        let c = TrainConfig::load(&common::config(file)).unwrap_or_else(|e| panic!("{e}"));
        c.validate(file).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.algorithm(), Algorithm::Ddpg, "{file}");
        assert_eq!(c.env, "LunarLanderContinuous-v3");
        assert_eq!(c.strategy.name(), want, "{file}");
        assert_eq!(c.eval_episodes, 50, "{file}");
        let d = c.ddpg();
        assert_eq!(
            (d.candidates, d.candidate_sigma, d.action_noise),
            (16, 0.3, 0.0)
        );
        match &c.strategy {
            StrategyConfig::RbeSoftmax(p) => {
                assert_eq!((p.tau_mt, p.tau_lt, p.tau), (2.0, 2.0, 5.0), "{file}")
            }
            StrategyConfig::EpsilonGreedy { epsilon, .. } => assert_eq!(*epsilon, 0.1),
            StrategyConfig::Softmax { tau } => assert_eq!(*tau, 5.0),
            o => panic!("{file}: {o:?}"),
        }
    }
    // The three differ only in [strategy].
    let strip = |t: String| {
        let i = t.find("\n[strategy]\n").unwrap();
        let j = t.find("\n[ddpg]\n").unwrap();
        let head: Vec<&str> = t[..i].lines().filter(|l| !l.starts_with('#')).collect();
        (head.join("\n"), t[j..].to_string())
    };
    let rb = strip(lunar("lunar-rb-ddpg.toml"));
    assert_eq!(rb, strip(lunar("lunar-ddpg-softmax.toml")));
    assert_eq!(rb, strip(lunar("lunar-ddpg-epsilon-greedy.toml")));
}

#[test]
fn algorithm_and_env_must_agree_and_unsupported_strategies_are_named() {
    let base = lunar("lunar-rb-ddpg.toml");
    let e = check(&set(&base, "env", "\"LunarLander-v3\""))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("algorithm = \"ddpg\" needs a continuous env") && e.contains("LunarLander-v3"),
        "{e}"
    );
    let e = check(&set(&load_default(), "env", "\"LunarLanderContinuous-v3\""))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("algorithm = \"dqn\" needs a discrete env"),
        "{e}"
    );
    let vdbe = base.replace("strategy = \"rbe-softmax\"", "strategy = \"vdbe-softmax\"");
    let vdbe: String = vdbe
        .lines()
        .filter(|l| !l.starts_with("tau_") && !l.starts_with("theta"))
        .collect::<Vec<_>>()
        .join("\n");
    let e = check(&vdbe).unwrap_err().to_string();
    assert!(e.contains("vdbe-softmax\" is not defined for DDPG"), "{e}");
    let both = format!("{base}\n[dqn]\nhidden = [8]\n");
    let e = check(&both).unwrap_err().to_string();
    assert!(
        e.contains("a [dqn] table is given but algorithm = \"ddpg\""),
        "{e}"
    );
    let e = check(&base.replace("[ddpg]\n", "[ddpg]\nactor_lr = 0.1\n"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("unknown field `actor_lr`"), "{e}");
    let e = check(&set(&base, "candidates", "0"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("ddpg.candidates = 0"), "{e}");
    // The paper's height reward is Acrobot's; a lander would silently train on its own.
    for env in ["LunarLander-v3", "LunarLanderContinuous-v3"] {
        let e = check(&format!("env = \"{env}\"\nreward = \"paper-height\"\n"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("reward = \"paper-height\" is the paper's Acrobot reward")
                && e.contains(env),
            "{e}"
        );
    }
}

/// The replay buffer holds `buffer_size` rows, or fewer where the budget (rounded up to whole
/// collects) never fills it; and a budget within `learning_starts` is warned of.
#[test]
fn the_replay_capacity_is_what_the_run_can_fill() {
    let c = check("env = \"Acrobot-v1\"\nnum_envs = 64\ntotal_steps = 10000\n[dqn]\nrollout_steps = 8\nbuffer_size = 1_000_000\nlearning_starts = 1000\n").unwrap();
    // 10000 steps are 20 collects of 64 × 8 = 512 rows: 10240.
    assert_eq!(c.replay_capacity(), 10_240);
    assert!(c.warnings().is_empty());
    let c = check("env = \"Acrobot-v1\"\nnum_envs = 64\ntotal_steps = 10000\n[dqn]\nrollout_steps = 8\nbuffer_size = 4096\nlearning_starts = 1000\n").unwrap();
    assert_eq!(c.replay_capacity(), 4096);
    let c =
        check("env = \"Acrobot-v1\"\ntotal_steps = 1000\n[dqn]\nlearning_starts = 1000\n").unwrap();
    let w = c.warnings();
    assert!(
        w.len() == 1
            && w[0].contains("total_steps = 1000 is not more than dqn.learning_starts = 1000"),
        "{w:?}"
    );
    // Past learning_starts, but in the one collect that reaches it: its updates would run
    // beside a next collect that the budget leaves out.
    let one = |total: u64| {
        check(&format!("env = \"Acrobot-v1\"\nnum_envs = 64\ntotal_steps = {total}\n[dqn]\nrollout_steps = 8\nlearning_starts = 100\n"))
            .unwrap()
            .warnings()
    };
    let w = one(512);
    assert!(
        w.len() == 1
            && w[0].contains("is 1 collect(s) of num_envs × rollout_steps = 512 env steps")
            && w[0].contains("at least 1024 env steps"),
        "{w:?}"
    );
    assert!(one(513).is_empty());
}

/// The keys `[dqn]` and `[ddpg]` share (the loop's: gamma, sizes, U) are checked alike in both,
/// each message naming its own table.
#[test]
fn the_loop_keys_are_checked_in_both_learner_tables() {
    for (base, table, with_ratio) in [
        (
            load_default(),
            "dqn",
            "updates_per_collect = 1\nreplay_ratio = 2.0",
        ),
        (
            lunar("lunar-rb-ddpg.toml"),
            "ddpg",
            "replay_ratio = 2.0\nupdates_per_collect = 1",
        ),
    ] {
        let u = if base.contains("\nupdates_per_collect =") {
            "updates_per_collect"
        } else {
            "replay_ratio"
        };
        // The table's U line replaced by `with`.
        let u_line = |with: &str| {
            base.lines()
                .map(|l| {
                    if l.starts_with(&format!("{u} =")) {
                        with
                    } else {
                        l
                    }
                })
                .collect::<Vec<_>>()
                .join("\n")
        };
        let cases = [
            (
                set(&base, "gamma", "1.5"),
                format!("{table}.gamma = 1.5 is outside [0, 1]"),
            ),
            (
                set(&base, "rollout_steps", "0"),
                format!("{table}.rollout_steps = 0 must be ≥ 1"),
            ),
            (
                set(&base, "batch_size", "0"),
                format!("{table}.batch_size = 0 must be ≥ 1"),
            ),
            (
                set(&base, "buffer_size", "10"),
                format!("{table}.buffer_size = 10 is smaller than {table}.batch_size"),
            ),
            (
                u_line(with_ratio),
                format!("{table}.updates_per_collect and {table}.replay_ratio are exclusive"),
            ),
            (
                u_line("updates_per_collect = 0"),
                format!("{table}.updates_per_collect = 0 must be ≥ 1"),
            ),
            (
                u_line("replay_ratio = -1.0"),
                format!("{table}.replay_ratio = -1 must be a finite number > 0"),
            ),
            (
                u_line(&format!("{u} = 1\nn_step = 0")),
                format!("{table}.n_step = 0 is outside 1..=100"),
            ),
            (
                u_line(&format!("{u} = 1\nn_step = 101")),
                format!("{table}.n_step = 101 is outside 1..=100"),
            ),
        ];
        for (text, want) in cases {
            let e = check(&text).unwrap_err().to_string();
            assert!(e.contains(&want), "want `{want}`, got: {e}");
        }
    }
}

#[test]
fn the_algorithm_follows_the_table_or_the_env_when_left_out() {
    let base = lunar("lunar-rb-ddpg.toml").replace("algorithm = \"ddpg\"\n", "");
    assert_eq!(check(&base).unwrap().algorithm(), Algorithm::Ddpg);
    // No [ddpg] table either: the continuous env picks DDPG with its defaults.
    let i = base.find("[ddpg]").unwrap();
    let c = check(&base[..i]).unwrap();
    assert_eq!(c.algorithm(), Algorithm::Ddpg);
    assert_eq!(c.ddpg(), vec_train::agents::ddpg::DdpgConfig::default());
    // The resolved config names the algorithm and the table it used.
    let back = TrainConfig::parse("back.toml", &c.to_toml().unwrap()).unwrap();
    assert_eq!(back, c);
    assert!(c.to_toml().unwrap().contains("algorithm = \"ddpg\""));
}

/// A config may leave keys out: they take the documented defaults (`env` is the only required
/// key); unknown keys stay errors.
#[test]
fn a_one_line_config_takes_the_documented_defaults() {
    use vec_train::agents::ddpg::DdpgConfig;
    use vec_train::explore::StrategyConfig;
    let c = check("env = \"LunarLanderContinuous-v3\"\n").unwrap();
    assert_eq!((c.num_envs, c.seed, c.total_steps), (1024, 0, 30_000_000));
    assert_eq!(
        c.strategy,
        StrategyConfig::paper_default("rbe-softmax").unwrap()
    );
    assert_eq!(c.ddpg(), DdpgConfig::default());
    let c = check("env = \"Acrobot-v1\"\nnum_envs = 64\n").unwrap();
    assert_eq!((c.num_envs, c.total_steps), (64, 12_000_000));
    let c = check("env = \"LunarLander-v3\"\ntotal_steps = 5000\n").unwrap();
    assert_eq!(c.total_steps, 5000);
    // An explicit 0 is not replaced by the default: validation names it.
    let e = check("env = \"Acrobot-v1\"\ntotal_steps = 0\n").unwrap_err();
    assert!(e.to_string().contains("total_steps = 0"), "{e}");
    let e = check("env = \"Acrobot-v1\"\nnum_env = 64\n").unwrap_err();
    assert!(e.to_string().contains("num_env"), "{e}");
}

/// ε-greedy keys that `decay_steps` would leave unused are refused, naming them: the schedule's
/// ends without a schedule, or the fixed ε beside one. VDBE's α is checked like τ and σ.
#[test]
fn strategy_keys_that_would_be_ignored_are_named() {
    let eg = |body: &str| {
        format!("env = \"Acrobot-v1\"\n[strategy]\nstrategy = \"epsilon-greedy\"\n{body}\n")
    };
    for body in [
        "epsilon_start = 1.0\nepsilon_end = 0.5",
        "epsilon_end = 0.5\ndecay_steps = 0",
    ] {
        let e = check_user(&eg(body)).unwrap_err();
        assert!(matches!(e, ConfigError::Invalid { .. }), "{body}: {e}");
        let m = e.to_string();
        assert!(
            m.contains("epsilon_end") && m.contains("decay_steps > 0"),
            "{m}"
        );
        assert!(m.contains("test.toml"), "{m}");
    }
    let m = check_user(&eg("epsilon = 0.2\ndecay_steps = 1000"))
        .unwrap_err()
        .to_string();
    assert!(m.contains("epsilon is the fixed ε"), "{m}");
    // What the shipped configs write, and a schedule, are fine.
    check_user(&eg("epsilon = 0.1\ndecay_steps = 0")).unwrap();
    // A run folder's config.toml writes every key out, the unused ones too: it reads back.
    let written = check(&eg("epsilon = 0.1")).unwrap().to_toml().unwrap();
    assert!(written.contains("epsilon_start"), "{written}");
    TrainConfig::parse("config.toml", &written).unwrap();
    // And trains again as a user's --config: the unused side is at its defaults, which set
    // nothing; so for a schedule's run folder.
    check_user(&written).unwrap();
    let schedule = eg("epsilon_start = 0.9\nepsilon_end = 0.02\ndecay_steps = 5000");
    let written = check_user(&schedule).unwrap().to_toml().unwrap();
    assert!(written.contains("epsilon = 0.1"), "{written}");
    check_user(&written).unwrap();
    check_user(&eg(
        "epsilon_start = 1.0\nepsilon_end = 0.05\ndecay_steps = 100000",
    ))
    .unwrap();

    let vdbe = |alpha: &str| {
        format!("env = \"Acrobot-v1\"\n[strategy]\nstrategy = \"vdbe-softmax\"\nalpha = {alpha}\n")
    };
    for bad in ["nan", "0.0", "-1.0", "inf"] {
        let m = check(&vdbe(bad)).unwrap_err().to_string();
        assert!(
            m.contains("alpha") && m.contains("must be > 0"),
            "{bad}: {m}"
        );
    }
    check(&vdbe("0.5")).unwrap();
}

/// Learner keys another key switches off are refused when set away from their defaults, as
/// ε-greedy's are: a hard-copy period beside Polyak averaging, a schedule's shape with no end
/// rate, a clip of target smoothing noise that is off. At their defaults they set nothing.
#[test]
fn learner_keys_that_would_be_ignored_are_named() {
    let dqn = load_default();
    let ddpg = lunar("lunar-rb-ddpg.toml");
    let no_end = |text: &str, keys: &[&str]| {
        text.lines()
            .filter(|l| {
                !keys
                    .iter()
                    .any(|k| l.trim_start().starts_with(&format!("{k} =")))
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    let dqn_no_end = no_end(&dqn, &["learning_rate_end"]);
    let ddpg_no_end = no_end(
        &ddpg,
        &["actor_learning_rate_end", "critic_learning_rate_end"],
    );
    let cosine = |t: &str, table: &str| {
        t.replace(
            &format!("[{table}]\n"),
            &format!("[{table}]\nlearning_rate_schedule = \"cosine\"\n"),
        )
    };
    let clip = ddpg.replace("[ddpg]\n", "[ddpg]\ntarget_noise_clip = 0.3\n");
    for (text, want) in [
        (
            set(&dqn, "target_update", "500"),
            "dqn.target_update = 500 is the period of hard target copies",
        ),
        (
            cosine(&dqn_no_end, "dqn"),
            "dqn.learning_rate_schedule = \"cosine\" shapes the decay to a learning_rate_end",
        ),
        (
            cosine(&ddpg_no_end, "ddpg"),
            "ddpg.learning_rate_schedule = \"cosine\"",
        ),
        (
            clip.clone(),
            "ddpg.target_noise_clip = 0.3 clips the target smoothing noise",
        ),
    ] {
        let m = check_user(&text).unwrap_err().to_string();
        assert!(m.contains(want) && m.contains("test.toml"), "{want}: {m}");
        assert!(!m.contains('\n'), "one line: {m}");
    }
    // The shipped values, a schedule with its end, and the clip beside its noise are fine.
    check_user(&set(&dqn, "target_update", "250")).unwrap();
    check_user(&cosine(&dqn, "dqn")).unwrap();
    check_user(&cosine(&ddpg, "ddpg")).unwrap();
    check_user(&dqn_no_end).unwrap();
    check_user(&clip.replace("[ddpg]\n", "[ddpg]\ntarget_noise = 0.2\n")).unwrap();
}

/// DDPG settings that pass their ranges but stop the run exploring or averaging: a Softmax
/// strategy with one candidate or no spread takes μ(s) alone, and Polyak rates that round to 0
/// in f32 never move the average (1e-60 scored as a frozen actor). ε-greedy, which scores no
/// candidates, may keep one.
#[test]
fn ddpg_settings_that_stop_exploring_or_averaging_are_refused() {
    let ddpg = lunar("lunar-rb-ddpg.toml");
    for (text, want) in [
        (
            set(&ddpg, "candidates", "1"),
            "ddpg.candidates = 1 and candidate_sigma = 0.3 leave",
        ),
        (
            set(&ddpg, "candidate_sigma", "0.0"),
            "candidate_sigma = 0 leave the Softmax",
        ),
        (
            set(&ddpg, "polyak_tau", "1e-60"),
            "ddpg.polyak_tau = 1e-60 is outside the learner's f32 range",
        ),
        (
            set(&ddpg, "eval_polyak_tau", "1e-60"),
            "ddpg.eval_polyak_tau = 1e-60 is outside",
        ),
        (
            set(&load_default(), "polyak_tau", "1e-60"),
            "dqn.polyak_tau = 1e-60 is outside",
        ),
    ] {
        let m = check(&text).unwrap_err().to_string();
        assert!(m.contains(want) && m.contains("test.toml"), "{want}: {m}");
    }
    let eg = lunar("lunar-ddpg-epsilon-greedy.toml");
    check(&set(&eg, "candidates", "1")).unwrap();
}

/// `strategy` written as a key at the top (or as an array of tables) is named as the table it is.
#[test]
fn a_strategy_outside_its_table_says_where_it_goes() {
    for text in [
        "env = \"Acrobot-v1\"\nstrategy = \"softmax\"\n",
        "env = \"Acrobot-v1\"\n[[strategy]]\nstrategy = \"softmax\"\n",
    ] {
        let e = check(text).unwrap_err();
        assert!(matches!(e, ConfigError::Parse { .. }), "{e}");
        let m = e.to_string();
        assert!(
            m.contains("`strategy` is a table") && m.contains("[strategy]"),
            "{m}"
        );
        assert!(!m.contains("enum"), "{m}");
    }
}

/// `precision = "f64"` is Acrobot-v1's; a lander config asking for it is refused, not run in f32.
#[test]
fn f64_precision_on_a_lander_is_refused() {
    let m = check("env = \"LunarLanderContinuous-v3\"\nprecision = \"f64\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        m.contains("precision = \"f64\"") && m.contains("f32 only"),
        "{m}"
    );
    check("env = \"LunarLanderContinuous-v3\"\nprecision = \"f32\"\n").unwrap();
    check("env = \"Acrobot-v1\"\nprecision = \"f64\"\n").unwrap();
}
