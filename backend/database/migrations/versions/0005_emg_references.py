"""emg_references: a patient's reference contractions (MVC) on the knee exoskeleton

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-15

One row per trial (a knee-exoskeleton session of mode "emg-reference"):
running, then done with the per-muscle MVC amplitudes in volts, or failed
with the reason. Reviews normalise a session's EMG by the patient's newest
reference finished before it started (backend.emg.reference_service).
"""
from alembic import op
import sqlalchemy as sa


revision = '0005'
down_revision = '0004'
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        'emg_references',
        sa.Column('id', sa.Integer(), nullable=False),
        sa.Column('patient_id', sa.Integer(), nullable=False),
        sa.Column('created_by', sa.Integer(), nullable=False),
        sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
        sa.Column('finished_at', sa.DateTime(timezone=True), nullable=True),
        sa.Column('device_id', sa.String(length=64), nullable=False),
        sa.Column('session_id', sa.String(length=36), nullable=True),
        sa.Column('status', sa.String(length=16), nullable=False),
        sa.Column('error', sa.String(length=500), nullable=True),
        sa.Column('mvc_V', sa.JSON(), nullable=True),
        sa.Column('mvc_rms_V', sa.JSON(), nullable=True),
        sa.Column('result', sa.JSON(), nullable=True),
        sa.ForeignKeyConstraint(['patient_id'], ['patients.id']),
        sa.ForeignKeyConstraint(['created_by'], ['users.id']),
        sa.PrimaryKeyConstraint('id'),
    )
    op.create_index('ix_emg_references_patient_id', 'emg_references', ['patient_id'])
    op.create_index('ix_emg_references_created_at', 'emg_references', ['created_at'])


def downgrade() -> None:
    op.drop_index('ix_emg_references_created_at', table_name='emg_references')
    op.drop_index('ix_emg_references_patient_id', table_name='emg_references')
    op.drop_table('emg_references')
