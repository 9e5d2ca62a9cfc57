//! The shaping benchmark's suite: the goals a planner is scored on, and how many grips each
//! allows (`clayform bench shape --suite FILE.toml`).

use std::path::Path;

use clayform_sim::Grip;
use serde::Deserialize;

use crate::goal::parse_grips;

/// A suite file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct SuiteFile {
    scene: Option<String>,
    #[serde(rename = "goal", default)]
    goals: Vec<GoalEntry>,
}

#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct GoalEntry {
    name: String,
    goal: Option<String>,
    from_grips: Option<String>,
    random_grips: Option<usize>,
    seed: Option<u64>,
    grips: Option<usize>,
}

/// Where a suite's goal comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum Source {
    /// What `clayform shape --goal` takes: a letter, `stamp:H1/H2`, a file.
    Spec(String),
    /// A reachable goal: the simulator's result of these grips.
    Grips(Vec<Grip>),
    /// A reachable goal from `grips` grips drawn from the scene's `[generate]`, by `seed`.
    Random {
        /// How many grips.
        grips: usize,
        /// The draws' seed.
        seed: u64,
    },
}

/// One goal of a suite.
#[derive(Clone, Debug, PartialEq)]
pub struct SuiteGoal {
    /// Its name: the directory its run goes to.
    pub name: String,
    /// What it is.
    pub source: Source,
    /// Grips allowed; `None` for a drawn goal is `shape`'s default, and a reachable goal's
    /// default is as many as made it.
    pub grips: Option<usize>,
}

impl SuiteGoal {
    /// Whether the goal is the simulator's result of known grips (its top score is 1).
    pub fn reachable(&self) -> bool {
        !matches!(self.source, Source::Spec(_))
    }

    /// The grips a run is allowed.
    pub fn grips_allowed(&self, default: usize) -> usize {
        self.grips.unwrap_or(match &self.source {
            Source::Spec(_) => default,
            Source::Grips(g) => g.len(),
            Source::Random { grips, .. } => *grips,
        })
    }
}

/// A benchmark suite: the scene and its goals.
#[derive(Clone, Debug, PartialEq)]
pub struct Suite {
    /// The scene (a file or a built-in name); `tabletop` where the file names none.
    pub scene: String,
    /// The goals, in order.
    pub goals: Vec<SuiteGoal>,
}

impl Suite {
    /// Reads and checks a suite file: every goal named once (a plain name: letters, digits,
    /// `-`, `_`, `.`), from exactly one of `goal`, `from_grips` and `random_grips` (`seed` with
    /// the last only), its grips parsed. Errors name the file and the goal.
    pub fn load(path: &Path) -> anyhow::Result<Suite> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        Suite::parse(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
    }

    /// [`Suite::load`] of a suite's text.
    pub fn parse(text: &str) -> anyhow::Result<Suite> {
        let file: SuiteFile =
            toml::from_str(text).map_err(|e| anyhow::anyhow!("{}", e.message()))?;
        if file.goals.is_empty() {
            anyhow::bail!("no [[goal]]");
        }
        let mut goals: Vec<SuiteGoal> = Vec::new();
        for g in file.goals {
            let bad = |m: &str| anyhow::anyhow!("goal `{}`: {m}", g.name);
            let plain = !g.name.is_empty()
                && g.name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
                && !g.name.starts_with('.');
            if !plain {
                return Err(bad("a name of letters, digits, `-`, `_` and `.` only"));
            }
            if goals.iter().any(|o| o.name == g.name) {
                return Err(bad("named twice"));
            }
            if g.grips == Some(0) {
                return Err(bad("grips = 0: a run needs at least one"));
            }
            let source = match (&g.goal, &g.from_grips, g.random_grips) {
                (Some(s), None, None) => Source::Spec(s.clone()),
                (None, Some(s), None) => {
                    Source::Grips(parse_grips(s).map_err(|e| bad(&format!("from_grips: {e}")))?)
                }
                (None, None, Some(0)) => return Err(bad("random_grips = 0")),
                (None, None, Some(n)) => Source::Random {
                    grips: n,
                    seed: g.seed.unwrap_or(0),
                },
                _ => return Err(bad("give exactly one of goal, from_grips and random_grips")),
            };
            if g.seed.is_some() && !matches!(source, Source::Random { .. }) {
                return Err(bad("seed applies to random_grips only"));
            }
            goals.push(SuiteGoal {
                name: g.name,
                source,
                grips: g.grips,
            });
        }
        Ok(Suite {
            scene: file.scene.unwrap_or_else(|| "tabletop".into()),
            goals,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suites_parse_and_bad_ones_name_the_goal() {
        let s = Suite::parse(
            "[[goal]]\nname = \"X\"\ngoal = \"X\"\ngrips = 3\n\n[[goal]]\nname = \"r1\"\nrandom_grips = 2\nseed = 4\n\n[[goal]]\nname = \"two\"\nfrom_grips = \"0,0,0.08,0,0.03;0,0,0.08,1.5708,0.03\"\n",
        )
        .unwrap();
        assert_eq!(s.scene, "tabletop");
        assert_eq!(s.goals[0].grips_allowed(8), 3);
        assert_eq!(s.goals[1].source, Source::Random { grips: 2, seed: 4 });
        assert_eq!(s.goals[1].grips_allowed(8), 2);
        assert_eq!(s.goals[2].grips_allowed(8), 2);
        assert!(!s.goals[0].reachable() && s.goals[2].reachable());
        let err = |t: &str| Suite::parse(t).unwrap_err().to_string();
        assert!(err("[[goal]]\nname = \"a\"\n").contains("goal `a`: give exactly one"));
        assert!(err("[[goal]]\nname = \"a/b\"\ngoal = \"X\"\n").contains("a name of"));
        assert!(
            err("[[goal]]\nname = \"a\"\nfrom_grips = \"0,0\"\n").contains("goal `a`: from_grips")
        );
        assert!(err("[[goal]]\nname = \"a\"\ngoal = \"X\"\nseed = 1\n").contains("seed applies"));
        assert!(err("[[goal]]\nname = \"a\"\ngoal = \"X\"\ncolour = 1\n").contains("colour"));
        assert!(err("scene = \"tabletop\"\n").contains("no [[goal]]"));
        assert!(
            err("[[goal]]\nname = \"a\"\ngoal = \"X\"\n[[goal]]\nname = \"a\"\ngoal = \"T\"\n")
                .contains("named twice")
        );
    }
}
