// Live EMG of a knee session on the page: raw and envelope windows per channel, and the
// relay's counters. Pure: no DOM.

import type { EmgMessage } from '../api/types';
import { RollingChannelBuffer, mergeByTime, type Columns } from './channelBuffer';

/** Volts on the wire, millivolts on screen (surface EMG is a fraction of a millivolt). */
export const V_TO_MV = 1000;

/** Readable muscle names of seed 000's channels. */
export const MUSCLE_LABELS: Record<string, string> = {
  rectus_femoris: 'rectus femoris',
  vastus_medialis: 'vastus medialis',
  vastus_lateralis: 'vastus lateralis',
};

export function muscleLabel(channel: string): string {
  return MUSCLE_LABELS[channel] ?? channel.replace(/_/g, ' ');
}

export interface EmgCounters {
  frames: number;
  gaps: number;
  missing_samples: number;
  rejected: number;
}

export class LiveEmg {
  readonly raw: RollingChannelBuffer;
  readonly envelope: RollingChannelBuffer;
  channels: string[] = [];
  counters: EmgCounters = { frames: 0, gaps: 0, missing_samples: 0, rejected: 0 };
  version = 0;

  constructor(windowS = 10) {
    this.raw = new RollingChannelBuffer(windowS, 40_000);
    this.envelope = new RollingChannelBuffer(windowS, 40_000);
  }

  push(msg: EmgMessage): void {
    if (msg.channels.length) this.channels = msg.channels;
    this.raw.push(msg.raw);
    if (msg.envelope.t_s.length) this.envelope.push(msg.envelope);
    this.counters = { frames: msg.frames, gaps: msg.gaps, missing_samples: msg.missing_samples, rejected: msg.rejected };
    this.version++;
  }

  /** Samples received per channel (raw, as the relay decimated them). */
  get total(): number {
    return this.raw.total;
  }

  /** Chart columns of one channel: time [s], raw [mV], envelope [mV]. */
  columns(channel: string): Columns {
    const [tr, r] = this.raw.columns([{ channel, factor: V_TO_MV }]);
    const [te, e] = this.envelope.columns([{ channel, factor: V_TO_MV }]);
    return mergeByTime({ t: tr, cols: [r ?? []] }, { t: te, cols: [e ?? []] });
  }
}
