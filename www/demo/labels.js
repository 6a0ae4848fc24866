// What the page calls things, for people: the protocol (worker-protocol.js) names them by id.

/** Each variant's name for people. */
export const LABELS = Object.freeze({ straight: "straightened", plain: "unstraightened" });
