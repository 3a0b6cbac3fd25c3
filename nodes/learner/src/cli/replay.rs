//! `learner replay`: a recorded episode drawn as a PNG strip and a GIF.

use anyhow::{Result, bail};

use crate::ReplayArgs;

pub(crate) fn run(args: ReplayArgs) -> Result<()> {
    if let Some(o) = &args.outcome
        && !["goal", "collision", "timeout"].contains(&o.as_str())
    {
        bail!("--outcome {o:?}: expected goal, collision or timeout");
    }
    if args.strip == 0 || args.strip > 50 {
        bail!("--strip {}: expected 1 to 50 snapshots", args.strip);
    }
    let output = args.output.clone().unwrap_or_else(|| {
        let stem = args
            .file
            .file_stem()
            .map_or_else(|| "recording".into(), |s| s.to_string_lossy().into_owned());
        args.file.with_file_name(format!("{stem}_replay"))
    });
    let options = learner::run::replay::ReplayOptions {
        index: args.episode,
        outcome: args.outcome,
        robot: args.robot,
        output,
        strip: args.strip,
    };
    let done = learner::run::replay::replay(&args.file, &options)?;
    if let Some(d) = &done.damage {
        tracing::warn!(
            "{} is damaged {d}; the episodes before the damage were read",
            args.file.display()
        );
    }
    println!(
        "episode {} of robot {} ({}, {} frames)",
        done.episode.get("index").map_or("?", String::as_str),
        done.episode.get("robot").map_or("0", String::as_str),
        done.episode
            .get("outcome")
            .map_or("outcome not recorded", String::as_str),
        done.frames
    );
    println!("strip: {}", done.png.display());
    println!("gif: {}", done.gif.display());
    Ok(())
}
