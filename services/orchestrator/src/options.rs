//! A job's options at the gRPC door: the proto message converts into
//! [`pipeline::JobOptions`] (defaults for what it leaves out) here and nowhere else.

pub use pipeline::job::{JobOptions, MAX_GENERATIONS, MAX_POPULATION};

/// The options of a gRPC submission, defaults for what it leaves out.
pub fn from_rpc(o: Option<&rpc::v1::JobOptions>) -> JobOptions {
    let d = JobOptions::default();
    let Some(o) = o else { return d };
    JobOptions {
        seed: o.seed.unwrap_or(d.seed),
        generations: o.generations.unwrap_or(d.generations),
        population: o.population.unwrap_or(d.population),
        coarse: o.coarse.unwrap_or(d.coarse),
        freeze_tool: o.freeze_tool.unwrap_or(d.freeze_tool),
        render: o.render.unwrap_or(d.render),
    }
}

/// The proto message of these options, every field set.
pub fn to_rpc(o: &JobOptions) -> rpc::v1::JobOptions {
    rpc::v1::JobOptions {
        seed: Some(o.seed),
        generations: Some(o.generations),
        population: Some(o.population),
        coarse: Some(o.coarse),
        freeze_tool: Some(o.freeze_tool),
        render: Some(o.render),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_go_through_the_proto_message_unchanged_and_gaps_take_the_defaults() {
        let o = JobOptions {
            seed: 9,
            generations: 3,
            population: 4,
            coarse: 1.5,
            freeze_tool: true,
            render: false,
        };
        assert_eq!(from_rpc(Some(&to_rpc(&o))), o);
        assert_eq!(from_rpc(None), JobOptions::default());
        let partial = rpc::v1::JobOptions { population: Some(8), ..Default::default() };
        assert_eq!(from_rpc(Some(&partial)), JobOptions { population: 8, ..JobOptions::default() });
    }
}
