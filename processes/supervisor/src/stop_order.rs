//! The shutdown order: which processes may be sent SIGTERM, given which have exited. It
//! follows the data flow: the sources first, then each process once the ones in its
//! `stop_after` have exited, the recorder last.

use crate::config::ProcessSpec;

/// Which processes may be sent SIGTERM now that those marked in `ended` have exited: the
/// sources first; every other process once the sources and everything in its `stop_after`
/// have exited; the recorder once every other process has, so that it records everything.
pub(crate) fn stoppable(specs: &[&ProcessSpec], ended: &[bool]) -> Vec<bool> {
    let all_ended = |wanted: &dyn Fn(&ProcessSpec) -> bool| {
        specs
            .iter()
            .zip(ended)
            .all(|(spec, &ended)| ended || !wanted(spec))
    };
    let sources_ended = all_ended(&|s| s.section.source);
    let others_ended = all_ended(&|s| !s.section.recorder);
    specs
        .iter()
        .map(|spec| {
            let upstream_ended = spec.section.stop_after.iter().all(|name| {
                specs
                    .iter()
                    .zip(ended)
                    .all(|(other, &ended)| ended || other.name != *name)
            });
            if spec.section.recorder {
                others_ended
            } else {
                upstream_ended && (spec.section.source || sources_ended)
            }
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    #![allow(clippy::unwrap_used)]

    use std::path::Path;

    use super::*;
    use crate::config::PipelineConfig;

    /// The vision pipeline's shape: camera -> extractor -> tracker, a plant source beside, a
    /// logger with no upstream, and the tap recording everything (the machine's tests stop it
    /// too).
    pub(crate) const PIPELINE: &str = r#"
[pipeline]
prefix = "t_"
[processes.tap]
binary = "true"
recorder = true
[processes.camera]
binary = "true"
source = true
[processes.plant]
binary = "true"
source = true
[processes.extractor]
binary = "true"
stop_after = ["camera"]
[processes.tracker]
binary = "true"
stop_after = ["extractor"]
[processes.logger]
binary = "true"
"#;

    /// Runs the shutdown rule to the end, everything signalled exiting at once: the waves.
    fn waves(text: &str) -> Vec<Vec<String>> {
        let config = PipelineConfig::parse(text, "t.toml", Some(Path::new("/bin"))).unwrap();
        let specs: Vec<&ProcessSpec> = config.processes.iter().collect();
        let mut ended = vec![false; specs.len()];
        let mut waves = Vec::new();
        while ended.iter().any(|e| !e) {
            let may = stoppable(&specs, &ended);
            let wave: Vec<usize> = (0..specs.len()).filter(|&i| may[i] && !ended[i]).collect();
            assert!(!wave.is_empty(), "shutdown stuck with {ended:?}");
            let mut names: Vec<String> = wave.iter().map(|&i| specs[i].name.clone()).collect();
            names.sort();
            for i in wave {
                ended[i] = true;
            }
            waves.push(names);
        }
        waves
    }

    #[test]
    fn shutdown_follows_sources_then_stop_after_then_the_recorder() {
        assert_eq!(
            waves(PIPELINE),
            [
                vec!["camera", "plant"],
                vec!["extractor", "logger"],
                vec!["tracker"],
                vec!["tap"],
            ]
        );
    }

    #[test]
    fn a_process_that_ended_early_does_not_hold_up_the_ones_after_it() {
        let config = PipelineConfig::parse(PIPELINE, "t.toml", Some(Path::new("/bin"))).unwrap();
        let specs: Vec<&ProcessSpec> = config.processes.iter().collect();
        let index = |name: &str| specs.iter().position(|s| s.name == name).unwrap();
        // The extractor crashed before the stop: once the sources are gone, the tracker goes.
        let mut ended = vec![false; specs.len()];
        ended[index("extractor")] = true;
        assert!(!stoppable(&specs, &ended)[index("tracker")]);
        ended[index("camera")] = true;
        ended[index("plant")] = true;
        let may = stoppable(&specs, &ended);
        assert!(may[index("tracker")] && may[index("logger")]);
        assert!(
            !may[index("tap")],
            "the recorder waits for the tracker and the logger"
        );
    }
}
