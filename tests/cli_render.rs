//! `vec-train render`: GIFs of the random policy on Acrobot-v1 and of Gymnasium's heuristic on
//! both landers at Gymnasium's screen sizes, and the bad inputs (one line, exit 2, nothing
//! written or overwritten). A checkpoint's greedy render is tested with the short training run
//! in `cli_train.rs`.

mod common;

use common::bin;

#[test]
fn policies_render_at_gymnasiums_screen_sizes() {
    let d = common::tmp_dir("vt-render", "ok");
    for (env, policy, size) in [
        ("Acrobot-v1", "random", (500, 500)),
        ("LunarLander-v3", "heuristic", (600, 400)),
        ("LunarLanderContinuous-v3", "heuristic", (600, 400)),
    ] {
        let gif = d.join(format!("{env}.gif"));
        let out = bin()
            .args([
                "render",
                "--env",
                env,
                "--policy",
                policy,
                "--episodes",
                "2",
            ])
            .args(["--max-steps", "30", "--every", "5", "--out"])
            .arg(&gif)
            .output()
            .unwrap();
        common::assert_success(&out);
        let said = String::from_utf8_lossy(&out.stdout);
        // Two episodes of 30 steps: a frame every 5th step (0, 5, …, 25) and the state each
        // episode ended in, after step 30.
        assert!(said.contains("(14 frames): 2 episode(s)"), "{env}: {said}");
        assert_eq!(common::gif_size(&gif), size, "{env}");
    }
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn bad_render_input_is_one_line_and_exit_2() {
    let d = common::tmp_dir("vt-render", "bad");
    let kept = d.join("kept.gif");
    std::fs::write(&kept, b"not to be overwritten").unwrap();
    let cases: [(&[&str], &str); 5] = [
        (
            &["--env", "Acrobot-v1", "--policy", "heuristic"],
            "has none",
        ),
        (
            &["--env", "Acrobot-v1", "--policy", "greedy"],
            "unknown --policy `greedy`",
        ),
        (&["--policy", "random"], "needs --env"),
        (
            &["--env", "CartPole-v1", "--policy", "random"],
            "unknown environment id",
        ),
        (&[], "render needs --checkpoint"),
    ];
    for (args, want) in cases {
        let out = bin()
            .arg("render")
            .args(args)
            .arg("--out")
            .arg(d.join("new.gif"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(!d.join("new.gif").exists(), "{args:?} wrote a file");
    }
    let out = bin()
        .args([
            "render",
            "--env",
            "Acrobot-v1",
            "--policy",
            "random",
            "--out",
        ])
        .arg(&kept)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("exists; pass --force"));
    assert_eq!(std::fs::read(&kept).unwrap(), b"not to be overwritten");
    // An --out that is not a GIF's name in an existing folder, and a zero step budget.
    let random = ["render", "--env", "Acrobot-v1", "--policy", "random"];
    for (out_path, extra, want) in [
        (d.join("frames.png"), None, "must end in .gif"),
        (d.clone(), None, "is a folder"),
        (d.join("nowhere").join("x.gif"), None, "does not exist"),
        (
            d.join("new.gif"),
            Some("--max-steps=0"),
            "--max-steps must be at least 1",
        ),
    ] {
        let out = bin()
            .args(random)
            .args(extra)
            .arg("--out")
            .arg(&out_path)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{want}: {err}");
        assert!(err.contains(want), "{want}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{want}: {err}");
    }
    let mut left: Vec<_> = std::fs::read_dir(&d)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    left.sort();
    assert_eq!(left, ["kept.gif"], "a refused render wrote a file");
    std::fs::remove_dir_all(&d).unwrap();
}

/// `--config` belongs to a checkpoint's run: beside --policy it is refused (it was ignored, a
/// file that does not exist too).
#[test]
fn a_config_without_a_checkpoint_is_refused() {
    let out = bin()
        .args(["render", "--env", "Acrobot-v1", "--policy", "random"])
        .args([
            "--config",
            "/nonexistent.toml",
            "--out",
            "/nonexistent/r.gif",
        ])
        .output()
        .unwrap();
    common::assert_refused(&out, "--config is the config of a --checkpoint's run");
    // So is a step cap past the time limit, which would not cap anything.
    let out = bin()
        .args(["render", "--env", "Acrobot-v1", "--policy", "random"])
        .args(["--max-steps", "600", "--out"])
        .arg(std::env::temp_dir().join(format!("vt-never-{}.gif", std::process::id())))
        .output()
        .unwrap();
    common::assert_refused(
        &out,
        "--max-steps 600 is past Acrobot-v1's time limit of 500",
    );
}

/// SIGTERM during a render stops it with exit 143 and removes the GIF it had begun: no
/// `.gif.tmp` is left, and no GIF is written under the name asked for.
#[test]
fn a_signal_stops_a_render_and_leaves_nothing() {
    let d = common::tmp_dir("vt-render", "sigterm");
    let gif = d.join("long.gif");
    let tmp = d.join("long.gif.tmp");
    // One SIGTERM stops it between steps, with its line; two back to back (GNU `timeout` signals
    // the command and then its process group) exit at once, and the temporary GIF goes too.
    for signals in [1, 2] {
        let mut child = bin()
            .args(["render", "--env", "LunarLander-v3", "--policy", "heuristic"])
            .args(["--episodes", "1000", "--out"])
            .arg(&gif)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // The temporary GIF is created after the handlers are installed.
        let start = std::time::Instant::now();
        while !tmp.exists() {
            if let Some(status) = child.try_wait().unwrap() {
                panic!("render ended ({status}) before it began its GIF");
            }
            assert!(
                start.elapsed().as_secs() < 60,
                "no {} after 60 s",
                tmp.display()
            );
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let pid = child.id().to_string();
        let kills = vec![format!("kill -TERM {pid}"); signals].join("; ");
        let sent = std::process::Command::new("sh")
            .args(["-c", &kills])
            .status()
            .unwrap();
        assert!(sent.success());
        let out = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(143), "{signals}: {stderr}");
        if signals == 1 {
            assert!(
                stderr.contains("interrupted by SIGTERM; no GIF written"),
                "{stderr}"
            );
        }
        assert!(!tmp.exists() && !gif.exists(), "{signals} signal(s)");
    }
    std::fs::remove_dir_all(&d).unwrap();
}
