//! `clayform generate`, `clayform verify`, `clayform view`.

use anyhow::Context;
use clayform_data::{DatasetSpec, Progress, contact_sheet};
use clayform_geom::io::png::write_rgb;

use crate::args::{GenerateArgs, VerifyArgs, ViewArgs};
use crate::{progress, scenes};

/// Generates (a shard of) a dataset.
pub fn generate(args: GenerateArgs) -> anyhow::Result<()> {
    let (mut text, path) = scenes::load_text(&args.scene).context("--scene")?;
    if let Some(g) = &args.generate {
        let over = std::fs::read_to_string(g)
            .with_context(|| format!("--generate {}: cannot read it", g.display()))?;
        text = clayform_data::GenerateConfig::replace_in(&text, &path, &over, g)?;
    }
    let spec = DatasetSpec::new(
        text,
        &path,
        args.seed,
        args.episodes,
        args.resolution,
        !args.no_noise,
    )?;
    let shard = args.shard.unwrap_or((0, 1));
    let shard_episodes = (shard.0..spec.episodes).step_by(shard.1).count();
    let pb = progress::bar(0, "generate");
    let frames = spec.frames_per_episode() as u64;
    let t0 = std::time::Instant::now();
    let summary = clayform_data::generate(&spec, &args.out, shard, &mut |p| match p {
        Progress::Episode { episode, index, of } => {
            if index == 0 {
                pb.set_length(of as u64 * frames);
            }
            pb.set_message(format!("episode {episode} ({}/{of})", index + 1));
        }
        Progress::Frame => pb.inc(1),
    })?;
    pb.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    // The shard's first episode, however this run got there: a resumed run writes the same.
    let first = summary
        .generated
        .iter()
        .chain(&summary.skipped)
        .min()
        .copied();
    // Shards of one dataset each write their own preview, so that none overwrites another's.
    let preview = match args.shard {
        Some((i, n)) => args.out.join(format!("preview.shard-{i}-of-{n}.png")),
        None => args.out.join("preview.png"),
    };
    if let Some(e) = first {
        // The middle of the first grip: fingers down, object deformed.
        let f = (1 + spec.scene.grip.closing_frames).min(spec.frames_per_episode() - 1);
        write_rgb(&preview, &contact_sheet(&args.out, e, f)?)?;
    }
    let s = &summary.seconds;
    eprintln!(
        "generate: shard {}/{}: {} episodes generated, {} already complete, {} redone; {} frames in {:.1} s ({:.2} frames/s: simulate {:.1} s, render {:.1} s, oracle {:.1} s, write {:.1} s); {} of {} episodes of the shard; wrote {} (preview {})",
        shard.0,
        shard.1,
        summary.generated.len(),
        summary.skipped.len(),
        summary.redone.len(),
        summary.frames,
        wall,
        summary.frames as f64 / wall.max(1e-9),
        s.simulate,
        s.render,
        s.oracle,
        s.write,
        summary.generated.len() + summary.skipped.len(),
        shard_episodes,
        args.out.display(),
        preview.display()
    );
    println!(
        "{}",
        serde_json::json!({
            "out": args.out.display().to_string(),
            "shard": [shard.0, shard.1],
            "generated": summary.generated,
            "skipped": summary.skipped,
            "redone": summary.redone,
            "frames": summary.frames,
            "wall_s": wall,
            "frames_per_s": summary.frames as f64 / wall.max(1e-9),
            "seconds": summary.seconds,
        })
    );
    Ok(())
}

/// Verifies a dataset.
pub fn verify(args: VerifyArgs) -> anyhow::Result<()> {
    let report = clayform_data::verify(&args.dir)?;
    for p in &report.problems {
        eprintln!("verify: {p}");
    }
    println!("{}", serde_json::to_string(&report)?);
    if !report.problems.is_empty() {
        anyhow::bail!(
            "{}: {} problem(s) in {} episodes, {} files checked",
            args.dir.display(),
            report.problems.len(),
            report.episodes_found,
            report.files_checked
        );
    }
    eprintln!(
        "verify: {}: {} episodes, {} files, all checksums match",
        args.dir.display(),
        report.episodes_found,
        report.files_checked
    );
    Ok(())
}

/// Writes a contact sheet of one frame.
pub fn view(args: ViewArgs) -> anyhow::Result<()> {
    let sheet = contact_sheet(&args.dir, args.episode, args.frame)?;
    write_rgb(&args.out, &sheet)?;
    eprintln!(
        "view: episode {} frame {}: {}×{} sheet written to {}",
        args.episode,
        args.frame,
        sheet.width,
        sheet.height,
        args.out.display()
    );
    Ok(())
}
